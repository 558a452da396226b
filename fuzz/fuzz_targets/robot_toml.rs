//! robot.toml text with the MICO URDF: a robot or an error naming the field, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

const URDF: &str = include_str!("../../robots/mico/mico.urdf");

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = primgrasp_robot::Robot::from_strings(text, URDF, std::path::Path::new("fuzz/robot.toml"));
    }
});
