//! Inputs the fuzzers found (`./x fuzz`), kept as regression tests: each reads to an error or a
//! cloud that round-trips, never a panic.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use primgrasp_cloud::recording::{read_recording_bytes, Pick};
use primgrasp_cloud::ros::{decode_pointcloud2, encode_pointcloud2, Encoding};

fn input(name: &str) -> Vec<u8> {
    std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fuzz_regressions")
            .join(name),
    )
    .expect("fixture")
}

/// `pointcloud2`, 2026-12-22: a ROS 1 message whose frame_id ends in NUL bytes. The decoder
/// stripped one, as for a CDR string, so the re-encoded message decoded to another frame_id.
#[test]
fn a_ros1_frame_id_ending_in_nul_round_trips() {
    let data = input("pointcloud2-trailing-nul.bin");
    for e in [Encoding::Cdr, Encoding::Ros1] {
        if let Ok((c, h)) = decode_pointcloud2(&data, e) {
            let (back, hb) = decode_pointcloud2(&encode_pointcloud2(&c, &h, e), e).unwrap();
            assert_eq!(hb, h, "{e:?}");
            assert_eq!(back.points.len(), c.points.len());
        }
    }
    let (_, h) = decode_pointcloud2(&data, Encoding::Ros1).unwrap();
    // ROS 1 strings have no terminator: the 26 bytes are the frame_id, NULs and all.
    assert_eq!(h.frame_id, "camera_depth_optical_fr\0\0\0");
}

/// `mcap`, 2026-12-22: a 751-byte recording whose Channel record claims a 4 GB topic string.
/// The mcap crate allocates the claimed length before reading it (libFuzzer's 2 GB malloc limit
/// stops there); Linux's overcommit never backs the untouched allocation, and the reader
/// returns its error.
#[test]
fn a_channel_claiming_a_4_gb_string_is_an_error() {
    let data = input("mcap-huge-string.mcap");
    let e = read_recording_bytes(&data, Pick::default()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "not a readable MCAP file: Record parse failed"
    );
}
