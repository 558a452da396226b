//! Records clouds as a ROS recording: each cloud file given becomes one
//! sensor_msgs/PointCloud2 message on `/camera/depth/points` (frame
//! `camera_depth_optical_frame`, 10 Hz), in an MCAP file with ROS 2's CDR serialization, or
//! ROS 1's with `--ros1`. An OUT ending in `.bag` gets a ROS 1 bag (format 2.0, indexed; its chunk
//! compressed with `--bz2` or `--lz4`) instead, one ending in `.db3` a ROS 2 bag's SQLite storage
//! file (CDR; `.db3.zstd`: compressed whole, as `--compression-mode file` writes it), and one ending in `.msg` the first cloud's bare message. The fuzzers' seeds, and a way to try
//! `--topic`/`--message` on a scan. A bag with `--tf x,y,z,qx,qy,qz,qw` also gets that pose on
//! `/tf_static` (`root` ← `camera_depth_optical_frame`), for `--camera-pose tf`.
//!
//! `cargo run --release -p primgrasp-cloud --example record -- OUT.mcap|OUT.bag|OUT.db3[.zstd] [--ros1] [--bz2|--lz4] [--tf POSE] CLOUD...`
use primgrasp_cloud::recording::write_recording_bytes;
use primgrasp_cloud::ros::{Encoding, Header};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((out, rest)) = args.split_first() else {
        return Err(
            "usage: record OUT.mcap|OUT.bag|OUT.db3[.zstd] [--ros1] [--bz2|--lz4] [--tf POSE] CLOUD..."
                .into(),
        );
    };
    let ros1 = rest.iter().any(|a| a == "--ros1");
    let compression = if rest.iter().any(|a| a == "--bz2") {
        primgrasp_cloud::bag::Compression::Bz2
    } else if rest.iter().any(|a| a == "--lz4") {
        primgrasp_cloud::bag::Compression::Lz4
    } else {
        primgrasp_cloud::bag::Compression::None
    };
    let tf = match rest.iter().position(|a| a == "--tf") {
        Some(k) => {
            let v = rest.get(k + 1).ok_or("--tf needs x,y,z,qx,qy,qz,qw")?;
            Some((k + 1, primgrasp_cloud::frames::parse_pose("--tf", v)?.0))
        }
        None => None,
    };
    let clouds = rest
        .iter()
        .enumerate()
        .filter(|(k, a)| !a.starts_with("--") && tf.is_none_or(|(at, _)| *k != at))
        .map(|(_, a)| a)
        .map(|f| primgrasp_cloud::io::read_cloud(Path::new(f)))
        .collect::<Result<Vec<_>, _>>()?;
    let header = Header::at(1_700_000_000_000_000_000, "camera_depth_optical_frame");
    let encoding = if ros1 { Encoding::Ros1 } else { Encoding::Cdr };
    // `OUT.db3.zstd`: the storage file compressed whole, as `--compression-mode file` leaves it.
    let whole_zstd = out.ends_with(".db3.zstd");
    let bytes = if out.ends_with(".db3") || whole_zstd {
        let messages: Vec<(Vec<u8>, u64)> = clouds
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let h = Header::at(
                    header.stamp_ns() + k as i128 * 100_000_000,
                    &header.frame_id,
                );
                let t = u64::try_from(h.stamp_ns()).unwrap_or(0);
                (
                    primgrasp_cloud::ros::encode_pointcloud2(c, &h, Encoding::Cdr),
                    t,
                )
            })
            .collect();
        let rows: Vec<(&str, &str, &[u8], u64)> = messages
            .iter()
            .map(|(d, t)| {
                (
                    "/camera/depth/points",
                    "sensor_msgs/msg/PointCloud2",
                    &d[..],
                    *t,
                )
            })
            .collect();
        let db = primgrasp_cloud::rosbag2::write_db3_bytes(&rows)?;
        if whole_zstd {
            zstd::encode_all(&db[..], 3)?
        } else {
            db
        }
    } else if out.ends_with(".bag") {
        let mut messages: Vec<_> = clouds
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let h = Header::at(
                    header.stamp_ns() + k as i128 * 100_000_000,
                    &header.frame_id,
                );
                let t = u64::try_from(h.stamp_ns()).unwrap_or(0);
                let data = primgrasp_cloud::ros::encode_pointcloud2(c, &h, Encoding::Ros1);
                primgrasp_cloud::bag::BagMessage::pointcloud2("/camera/depth/points", data, t)
            })
            .collect();
        if let Some((_, pose)) = tf {
            use primgrasp_cloud::tf::{encode_tf_message, TransformStamped};
            let t = TransformStamped {
                header: Header::at(header.stamp_ns(), "root"),
                child_frame_id: header.frame_id.clone(),
                transform: pose,
            };
            messages.insert(
                0,
                primgrasp_cloud::bag::BagMessage {
                    topic: "/tf_static",
                    type_name: "tf2_msgs/TFMessage",
                    md5sum: "94810edda583a504dfda3829e70d7eec",
                    definition: "geometry_msgs/TransformStamped[] transforms\n",
                    data: std::borrow::Cow::Owned(encode_tf_message(&[t], Encoding::Ros1)),
                    time_ns: u64::try_from(header.stamp_ns()).unwrap_or(0),
                },
            );
        }
        primgrasp_cloud::bag::write_bag_bytes(&messages, compression)?
    } else if out.ends_with(".msg") {
        let first = clouds.first().ok_or("no cloud given")?;
        primgrasp_cloud::ros::encode_pointcloud2(first, &header, encoding)
    } else {
        write_recording_bytes(&[("/camera/depth/points", &clouds)], &header, encoding)?
    };
    primgrasp_cloud::io::write_atomic(Path::new(out), &bytes)?;
    eprintln!("wrote {out}: {} messages", clouds.len());
    Ok(())
}
