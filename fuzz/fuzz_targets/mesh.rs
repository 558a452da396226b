//! OBJ and STL readers: any bytes give a mesh or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = primgrasp_synth::mesh::parse_obj(data);
    let _ = primgrasp_synth::mesh::parse_stl(data);
});
