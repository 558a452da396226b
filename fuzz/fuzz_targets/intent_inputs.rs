//! The intent command's inputs (a poses CSV, a detect.json): candidates or poses, or an error
//! naming the line or field, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let p = std::path::Path::new("fuzz/input");
        let _ = primgrasp::intentcmd::parse_poses_csv(text, p);
        let _ = primgrasp::intentcmd::parse_grasps(text, p);
    }
});
