//! URDF text with the MICO's robot.toml: a robot or an error naming the item, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

const CONFIG: &str = include_str!("../../robots/mico/robot.toml");

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = primgrasp_robot::Robot::from_strings(CONFIG, text, std::path::Path::new("fuzz/robot.toml"));
    }
});
