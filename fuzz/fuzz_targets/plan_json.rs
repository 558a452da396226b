//! plan.json files: any text gives a plan or an error naming the field, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

static ROBOT: OnceLock<primgrasp_robot::Robot> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let robot = ROBOT.get_or_init(|| primgrasp_robot::Robot::builtin_mico().expect("built-in MICO"));
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = primgrasp::pickcmd::parse_plan(text, std::path::Path::new("fuzz/plan.json"), robot);
    }
});
