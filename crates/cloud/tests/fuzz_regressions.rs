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

/// `mcap`, 2026-12-22: a recording whose zstd chunk holds a record cut short. The mcap crate's
/// linear reader indexes past the end of it and panics (mcap 0.26.0,
/// `sans_io/linear_reader.rs:543`); the read catches it and names the file as unreadable.
#[test]
fn a_chunk_that_panics_the_mcap_crate_is_an_error() {
    let data = input("mcap-chunk-slice-panic.mcap");
    let e = read_recording_bytes(&data, Pick::default()).unwrap_err();
    // The crate's own panic message differs by profile: release indexes past the record
    // ("range start index 9 out of range for slice of length 8"), a debug build's overflow
    // check stops one step earlier ("attempt to add with overflow").
    assert!(
        e.to_string()
            .starts_with("not a readable MCAP file: the mcap reader failed on it ("),
        "{e}"
    );
}

/// `pointcloud2`, 2026-12-22: a ROS 1 stamp of 4294967295 s and 3271557119 ns (a sender may
/// leave nsecs ≥ 10⁹). Summed into nanoseconds and split again it came back as 2 s: the header
/// keeps both fields as recorded.
#[test]
fn an_unnormalized_stamp_round_trips() {
    let data = input("pointcloud2-unnormalized-stamp.bin");
    let (c, h) = decode_pointcloud2(&data, Encoding::Ros1).unwrap();
    assert_eq!((h.sec, h.nanosec), (4_294_967_295, 3_271_557_119));
    let (_, hb) =
        decode_pointcloud2(&encode_pointcloud2(&c, &h, Encoding::Ros1), Encoding::Ros1).unwrap();
    assert_eq!(hb, h);
}

/// `mcap`, 2026-12-22: a zstd chunk claiming 8 EB uncompressed. The mcap crate sizes its buffer
/// to the claim before decompressing, and the allocation fails (an abort, not a panic); the
/// reader now checks each chunk's claim against its compressed size first.
#[test]
fn a_chunk_claiming_exabytes_is_an_error() {
    let data = input("mcap-chunk-claims-exabytes.mcap");
    let e = read_recording_bytes(&data, Pick::default()).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("not a readable MCAP file: the chunk at byte "),
        "{e}"
    );
    assert!(e.to_string().contains("(more than 1024×)"), "{e}");
}

/// `mcap`, 2026-12-22: a message record inside a zstd chunk claiming 7 EB; the crate sizes a
/// buffer to it (an abort). A chunk's records are now checked to end inside it.
#[test]
fn a_record_running_past_its_chunk_is_an_error() {
    let data = input("mcap-chunk-record-claims-exabytes.mcap");
    let e = read_recording_bytes(&data, Pick::default()).unwrap_err();
    assert!(
        e.to_string().starts_with(
            "not a readable MCAP file: the chunk at byte 45 holds a record (opcode 0x05) claiming "
        ),
        "{e}"
    );
}

/// `mcap`, 2026-12-22: a zstd chunk whose stream breaks after a record header claiming 8 EB;
/// the crate acts on the records decoded before the fault. A chunk that does not decompress is
/// now an error before the crate reads it.
#[test]
fn a_chunk_whose_stream_breaks_is_an_error() {
    let data = input("mcap-chunk-corrupt-stream.mcap");
    let e = read_recording_bytes(&data, Pick::default()).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("not a readable MCAP file: the chunk at byte "),
        "{e}"
    );
}
