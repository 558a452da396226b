//! Pick scene files: any text gives a scene or an error naming the field, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = primgrasp::pickcmd::PickScene::parse(text, std::path::Path::new("fuzz/pick.toml"));
    }
});
