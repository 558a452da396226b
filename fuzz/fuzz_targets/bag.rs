//! ROS 1 bags: any bytes after the bag magic give a cloud (and its transforms) or an error naming
//! what is wrong, never a panic; a cloud read is the size its message says.
#![no_main]
use libfuzzer_sys::fuzz_target;
use primgrasp_cloud::bag::MAGIC;
use primgrasp_cloud::recording::{read_recording_bytes, read_recording_tf_bytes, Pick};

fuzz_target!(|data: &[u8]| {
    // Always a bag: the fuzzer's bytes follow the magic (the MCAP target covers the rest).
    let mut bytes = MAGIC.to_vec();
    bytes.extend_from_slice(data.strip_prefix(MAGIC).unwrap_or(data));
    for index in [0, 1] {
        if let Ok(r) = read_recording_bytes(&bytes, Pick { topic: None, index }) {
            assert_eq!(r.cloud.points.len(), r.cloud.width * r.cloud.height);
        }
    }
    // And with its /tf_static and /tf read to the end, and the cloud's frame looked up.
    if let Ok((r, tree)) = read_recording_tf_bytes(&bytes, Pick::default()) {
        let _ = tree.lookup("root", &r.header.frame_id, r.header.stamp_ns());
    }
});
