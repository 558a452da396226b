//! Records clouds as a ROS recording: each cloud file given becomes one
//! sensor_msgs/PointCloud2 message on `/camera/depth/points` (frame
//! `camera_depth_optical_frame`, 10 Hz), in an MCAP file with ROS 2's CDR serialization, or
//! ROS 1's with `--ros1`. An OUT ending in `.msg` gets the first cloud's bare message instead.
//! The fuzzers' seeds, and a way to try `--topic`/`--message` on a scan.
//!
//! `cargo run --release -p primgrasp-cloud --example record -- OUT.mcap [--ros1] CLOUD...`
use primgrasp_cloud::recording::write_recording_bytes;
use primgrasp_cloud::ros::{Encoding, Header};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((out, rest)) = args.split_first() else {
        return Err("usage: record OUT.mcap [--ros1] CLOUD...".into());
    };
    let ros1 = rest.iter().any(|a| a == "--ros1");
    let clouds = rest
        .iter()
        .filter(|a| *a != "--ros1")
        .map(|f| primgrasp_cloud::io::read_cloud(Path::new(f)))
        .collect::<Result<Vec<_>, _>>()?;
    let header = Header::at(1_700_000_000_000_000_000, "camera_depth_optical_frame");
    let encoding = if ros1 { Encoding::Ros1 } else { Encoding::Cdr };
    let bytes = if out.ends_with(".msg") {
        let first = clouds.first().ok_or("no cloud given")?;
        primgrasp_cloud::ros::encode_pointcloud2(first, &header, encoding)
    } else {
        write_recording_bytes(&[("/camera/depth/points", &clouds)], &header, encoding)?
    };
    primgrasp_cloud::io::write_atomic(Path::new(out), &bytes)?;
    eprintln!("wrote {out}: {} messages", clouds.len());
    Ok(())
}
