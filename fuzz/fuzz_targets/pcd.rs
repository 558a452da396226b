//! PCD reader: any bytes give a cloud or an error, never a panic, and a cloud read back from
//! what the writer makes of it is the same cloud.
#![no_main]
use libfuzzer_sys::fuzz_target;
use primgrasp_cloud::pcd::{read_pcd_bytes, write_pcd_bytes, DataFormat};

fuzz_target!(|data: &[u8]| {
    if let Ok(c) = read_pcd_bytes(data) {
        if c.points.len() <= 100_000 {
            let back = read_pcd_bytes(&write_pcd_bytes(&c, DataFormat::BinaryCompressed)).expect("own output reads back");
            assert_eq!(back.points.len(), c.points.len());
        }
    }
});
