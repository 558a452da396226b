//! robot.toml text with the MICO URDF: a robot or an error naming the field, never a panic.
//!
//! The URDF is parsed once (the `urdf` target fuzzes its parser): each execution parses the
//! robot.toml and builds the robot from it, as `Robot::from_strings` does.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use std::sync::OnceLock;

const URDF: &str = include_str!("../../robots/mico/mico.urdf");

fn urdf() -> &'static urdf_rs::Robot {
    static PARSED: OnceLock<urdf_rs::Robot> = OnceLock::new();
    PARSED.get_or_init(|| urdf_rs::read_from_string(URDF).expect("the MICO URDF parses"))
}

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let path = Path::new("fuzz/robot.toml");
        if let Ok(config) = primgrasp_robot::RobotConfig::parse(text, path) {
            let urdf_path = config.urdf_path();
            let _ = primgrasp_robot::Robot::from_parts(config, urdf().clone(), &urdf_path);
        }
    }
});
