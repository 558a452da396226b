//! MCAP recordings: any bytes give a cloud or an error naming what is wrong, never a panic; a
//! cloud read is the size its message says.
#![no_main]
use libfuzzer_sys::fuzz_target;
use primgrasp_cloud::recording::{read_recording_bytes, Pick};

fuzz_target!(|data: &[u8]| {
    for index in [0, 1] {
        if let Ok(r) = read_recording_bytes(data, Pick { topic: None, index }) {
            assert_eq!(r.cloud.points.len(), r.cloud.width * r.cloud.height);
        }
    }
});
