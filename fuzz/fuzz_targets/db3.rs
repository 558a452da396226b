//! ROS 2 bags' SQLite storage (.db3, or .db3.zstd compressed whole): any bytes given as a database give a cloud (and its
//! transforms) or an error naming what is wrong, never a panic; a cloud read is the size its
//! message says. (SQLite's own parsing is fuzzed upstream; this is our use of its rows.)
#![no_main]
use libfuzzer_sys::fuzz_target;
use primgrasp_cloud::recording::{read_recording_bytes, read_recording_tf_bytes, Pick};
use primgrasp_cloud::rosbag2::MAGIC;

/// A zstd frame's first bytes: a storage file compressed whole (`--compression-mode file`).
const ZSTD: [u8; 4] = [0x28, 0xB5, 0x2F, 0xFD];

fuzz_target!(|data: &[u8]| {
    let bytes = if data.starts_with(&ZSTD) {
        data.to_vec()
    } else {
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(data.strip_prefix(MAGIC).unwrap_or(data));
        b
    };
    if let Ok(r) = read_recording_bytes(&bytes, Pick { topic: None, index: 0 }) {
        assert_eq!(r.cloud.points.len(), r.cloud.width * r.cloud.height);
    }
    if let Ok((r, tree)) = read_recording_tf_bytes(&bytes, Pick::default()) {
        let _ = tree.lookup("root", &r.header.frame_id, r.header.stamp_ns());
    }
});
