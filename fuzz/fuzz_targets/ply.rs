//! PLY reader: any bytes give a cloud or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = primgrasp_cloud::ply::read_ply_bytes(data);
});
