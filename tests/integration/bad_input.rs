//! The bad-input contract, one table for every command: each malformed file, value or request
//! gets exactly one `error:` sentence (the last line on stderr, word for word as below), exit
//! status 1, no panic, and no file written. The README's "Bad input" table lists the same cases;
//! `the_readme_lists_every_bad_input` keeps the two in step.
//!
//! Each case runs in a folder holding its inputs (`in/…`), with any output pointed into `out/`;
//! after it the folder's files are exactly what they were. `{repo}` stands for the checkout.

use crate::common::{bin, run_ok, temp_dir};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// (command, what is wrong, arguments, the error sentence after `error: `)
type Case = (
    &'static str,
    &'static str,
    &'static [&'static str],
    &'static str,
);

const CASES: &[Case] = &[
    ("segment", "missing file", &["segment", "in/nope.pcd"],
     "in/nope.pcd: No such file or directory (os error 2)"),
    ("segment", "truncated binary PCD", &["segment", "in/trunc.pcd"],
     "in/trunc.pcd: byte 79: truncated binary data: 10 points of 12 bytes need 120 bytes, the file has 4"),
    ("segment", "PCD header: POINTS ≠ WIDTH × HEIGHT", &["segment", "in/bad.pcd"],
     "in/bad.pcd: line 6: POINTS 5 ≠ WIDTH 2 × HEIGHT 2 = 4"),
    ("segment", "empty cloud", &["segment", "in/empty.pcd"],
     "in/empty.pcd: the cloud has no points"),
    ("segment", "only NaN points", &["segment", "in/nan.pcd"],
     "in/nan.pcd: no points to segment: 0 finite points, none with camera depth in [0.4, 1.6] m (set the depth range, or check the cloud's units are metres)"),
    ("segment", "no table (points scattered in a box)", &["segment", "in/noplane.pcd"],
     "in/noplane.pcd: no support plane: 3000 candidate points; best plane has 176 inliers, fewer than 1000"),
    ("segment", "PLY vertex without z", &["segment", "in/bad.ply"],
     "in/bad.ply: line 5: vertex element lacks x, y or z"),
    ("segment", "unknown cloud format", &["segment", "in/scan.xyz"],
     "in/scan.xyz: unknown cloud format (expected .pcd, .ply, .png, or a ROS recording: .mcap, .bag, .db3 or a ROS 2 bag folder)"),
    ("segment", "MCAP recording: message past the last", &["segment", "in/rec.mcap", "--message", "5"],
     "in/rec.mcap: topic /camera/depth/points has 2 messages; --message 5 is past the last (they count from 0)"),
    ("segment", "MCAP recording: no such topic", &["segment", "in/rec.mcap", "--topic", "/camera/points"],
     "in/rec.mcap: no PointCloud2 topic \"/camera/points\" in the recording (its PointCloud2 topics: /camera/depth/points)"),
    ("segment", "MCAP recording: two PointCloud2 topics, none chosen", &["segment", "in/two.mcap"],
     "in/two.mcap: /camera/left/points (1 message), /camera/right/points (1 message): several PointCloud2 topics; choose one with --topic"),
    ("segment", "MCAP recording cut short", &["segment", "in/cut.mcap"],
     "in/cut.mcap: not a readable MCAP file: MCAP file ended in the middle of a record"),
    ("segment", "ROS 1 bag: message past the last", &["segment", "in/rec.bag", "--message", "2"],
     "in/rec.bag: topic /camera/depth/points has 2 messages; --message 2 is past the last (they count from 0)"),
    ("segment", "ROS 1 bag cut short", &["segment", "in/cut.bag"],
     "in/cut.bag: not a readable ROS bag: the record at byte 4109 claims 1176 bytes of data, past the end (42 bytes left)"),
    ("segment", "ROS 1 bag: a bz2 chunk claiming more than it holds", &["segment", "in/lie.bag"],
     "in/lie.bag: not a readable ROS bag: the chunk at byte 4109 decompresses to 1176 bytes, not the 1177 it claims"),
    ("segment", "ROS 2 bag (.db3) cut short", &["segment", "in/cut.db3"],
     "in/cut.db3: not a readable ROS 2 bag (SQLite): SQLite cannot read it (database disk image is malformed)"),
    ("segment", "a folder that is not a ROS 2 bag", &["segment", "in/notabag"],
     "in/notabag: a folder, but not a ROS 2 bag: no metadata.yaml listing its files, and no .db3 or .mcap file in it"),
    ("segment", "--camera-pose tf on a PCD", &["segment", "in/scan.pcd", "--camera-pose", "tf"],
     "in/scan.pcd: --camera-pose tf reads a recording's /tf and /tf_static; this is not a recording (.mcap, .bag, .db3 or a ROS 2 bag folder)"),
    ("segment", "--camera-pose tf, a recording without /tf", &["segment", "in/rec.bag", "--camera-pose", "tf:root"],
     "in/rec.bag: --camera-pose tf: the recording has no /tf or /tf_static transforms"),
    ("segment", "--topic on a PCD", &["segment", "in/scan.pcd", "--topic", "/camera/depth/points"],
     "in/scan.pcd: --topic and --message choose a message of a recording (.mcap, .bag, .db3 or a ROS 2 bag folder); this is not one"),
    ("segment", "NaN in --camera-pose", &["segment", "in/scan.pcd", "--camera-pose", "0,0,1,0,0,nan,1"],
     "invalid --camera-pose: qz = NaN is not a finite number"),
    ("segment", "non-unit quaternion", &["segment", "in/scan.pcd", "--camera-pose", "0,0,1,0,0,0,3"],
     "invalid --camera-pose: quaternion (x y z w) = (0, 0, 0, 3) has norm 3.000000, not 1 (tolerance 0.001)"),
    ("segment", "3 numbers for a pose", &["segment", "in/scan.pcd", "--camera-pose", "0,0,1"],
     "invalid --camera-pose: expected 7 numbers x,y,z,qx,qy,qz,qw (metres, quaternion x y z w), got 3"),
    ("segment", "negative cluster tolerance", &["segment", "in/scan.pcd", "--cluster-tol", "-1"],
     "in/scan.pcd: invalid parameter cluster tolerance = -1: must be a positive number of metres"),
    ("segment", "picture too small", &["segment", "in/scan.pcd", "--viz", "out/a.png", "--viz-size", "0x10"],
     "--viz-size 0x10: need a width of 320 to 8192 px and a height of 240 to 8192 px"),
    ("detect", "HTML into a missing folder", &["detect", "in/scan.pcd", "--html", "out/nodir/x.html"],
     "out/nodir/x.html: the folder out/nodir does not exist"),
    ("detect", "robot folder that does not exist", &["detect", "in/scan.pcd", "--robot", "in/norobot"],
     "in/norobot/robot.toml: cannot read the robot config: No such file or directory (os error 2)"),
    ("feasible", "negative pre-grasp distance", &["feasible", "in/scan.pcd", "--pregrasp=-1"],
     "--pregrasp = -1: need a distance in metres in [0, 1)"),
    ("ik", "zero quaternion", &["ik", "--pose", "0.3,0,0.3,0,0,0,0"],
     "invalid --pose: quaternion (x y z w) = (0, 0, 0, 0) has norm 0.000000, not 1 (tolerance 0.001)"),
    ("ik", "pose list entry not 7 numbers", &["ik", "--poses", "in/poses.json"],
     "in/poses.json[0]: expected [x, y, z, qx, qy, qz, qw] (7 numbers; m, quaternion x y z w), got {\"position\":[0.3,0]}"),
    ("ik", "robot.toml with an unknown key", &["ik", "--pose", "0.3,0,0.3,0,0,0,1", "--robot", "in/badrobot"],
     "in/badrobot/robot.toml: line 1, column 1: unknown field `name`, expected one of `robot`, `gripper`, `named`, `acceleration_limits`, `self_collision`, `sim`"),
    ("ik", "URDF without a configured joint", &["ik", "--pose", "0.3,0,0.3,0,0,0,1", "--robot", "in/badurdf"],
     "in/badurdf/robot.toml: robot.joints[2]: \"m1n6s200_joint_3\" is not a joint of the URDF"),
    ("synth", "unknown built-in scene", &["synth", "--builtin", "nosuch", "--out", "out/x.pcd"],
     "unknown built-in scene \"nosuch\" (known: default, mug, primitives)"),
    ("synth", "zero size", &["synth", "in/zero.toml", "--out", "out/x.pcd"],
     "in/zero.toml: objects[0].size[1]: 0 is not a size in metres (0, 5)"),
    ("synth", "unknown object kind", &["synth", "in/pyr.toml", "--out", "out/x.pcd"],
     "in/pyr.toml: line 2, column 8: unknown variant `pyramid`, expected one of `sphere`, `cylinder`, `box`, `mug`, `bowl`, `mesh`"),
    ("synth", "misspelt field", &["synth", "in/unk.toml", "--out", "out/x.pcd"],
     "in/unk.toml: line 1, column 1: unknown field `colour`, expected one of `position`, `elevation`, `mass`, `rgb`, `size`, `yaw_deg`"),
    ("synth", "output into a missing folder", &["synth", "--builtin", "default", "--out", "out/nodir/x.pcd"],
     "out/nodir/x.pcd: the folder out/nodir does not exist"),
    ("pick", "missing scene file", &["pick", "in/nope.toml", "--out", "out/plan.json"],
     "in/nope.toml: cannot read the pick scene: No such file or directory (os error 2)"),
    ("pick", "a scene's camera pose neither 7 numbers nor tf", &["pick", "in/badpose.toml", "--out", "out/plan.json"],
     "in/badpose.toml: line 3, column 15: cloud.camera_pose: expected [x, y, z, qx, qy, qz, qw] (world_from_camera), or \"tf\" or \"tf:FRAME\" (from the recording's /tf)"),
    ("pick", "a negative noise seed", &["pick", "in/badseed.toml", "--out", "out/plan.json"],
     "in/badseed.toml: line 3, column 8: cloud.seed: -1 is negative (a seed is a whole number from 0 to 18446744073709551615)"),
    ("pick", "unknown named start", &["pick", "{repo}/scenes/pick/sphere.toml", "--start", "Nowhere", "--out", "out/plan.json"],
     "configuration \"Nowhere\": not in {repo}/scenes/pick/../../robots/mico/robot.toml [named] (has: Home, Retract, Vertical)"),
    ("pick", "5 joint values for a 6-joint arm", &["pick", "{repo}/scenes/pick/sphere.toml", "--start", "1,2,3,4,5", "--out", "out/plan.json"],
     "--start \"1,2,3,4,5\": expected 6 comma-separated numbers, got 5"),
    ("pick", "start outside a joint limit", &["pick", "{repo}/scenes/pick/sphere.toml", "--start", "4.8,10,1,4.2,1.4,1.3", "--out", "out/plan.json"],
     "--start: joint 2 (m1n6s200_joint_2) = 10 rad is outside its limits [0.872665, 5.410521] rad"),
    ("pick", "zero velocity scale", &["pick", "{repo}/scenes/pick/sphere.toml", "--velocity-scale", "0", "--out", "out/plan.json"],
     "--velocity-scale 0: need a factor in (0, 1] of the URDF's velocity limits"),
    ("pick", "clearance of 1 m", &["pick", "{repo}/scenes/pick/sphere.toml", "--clearance", "1", "--out", "out/plan.json"],
     "--clearance 1: need a distance in metres in [0, 0.1]"),
    ("pick", "every grasp out of reach", &["pick", "{repo}/scenes/pick/out_of_reach.toml", "--out", "out/plan.json"],
     "{repo}/scenes/pick/out_of_reach.toml: nothing can be picked (2 grasps of 2 objects tried; reasons above)"),
    ("pick", "a cloud without its camera pose", &["pick", "--cloud", "in/scan.pcd", "--out", "out/plan.json"],
     "--cloud needs --camera-pose x,y,z,qx,qy,qz,qw (base_from_camera), or --camera-pose tf for a recording with the camera's /tf"),
    ("pick", "a cloud with no table", &["pick", "--cloud", "in/noplane.pcd", "--camera-pose", "0,0,1,0,0,0,1", "--out", "out/plan.json"],
     "in/noplane.pcd: no support plane: 3000 candidate points, planes tilted more than 15° from base z ignored; best plane has 127 inliers, fewer than 1000"),
    ("validate", "plan for another robot", &["validate", "{repo}/scenes/pick/sphere.toml", "in/other_robot.json"],
     "in/other_robot.json: joint_names [\"j1\", \"j2\", \"j3\", \"j4\", \"j5\", \"j6\"] are not the robot's [\"m1n6s200_joint_1\", \"m1n6s200_joint_2\", \"m1n6s200_joint_3\", \"m1n6s200_joint_4\", \"m1n6s200_joint_5\", \"m1n6s200_joint_6\"]"),
    ("validate", "a position that is not a number", &["validate", "{repo}/scenes/pick/sphere.toml", "in/nan_plan.json"],
     "in/nan_plan.json: points[3].positions[1]: invalid type: null, expected f64"),
    ("validate", "uneven sample times", &["validate", "{repo}/scenes/pick/sphere.toml", "in/time_plan.json"],
     "in/time_plan.json: points[5].time_from_start = 0.04: validate expects a fixed rate (0.01 s)"),
    ("validate", "5 positions in a point", &["validate", "{repo}/scenes/pick/sphere.toml", "in/short_plan.json"],
     "in/short_plan.json: points[0].positions: need 6 finite values"),
    ("validate", "no points", &["validate", "{repo}/scenes/pick/sphere.toml", "in/empty_plan.json"],
     "in/empty_plan.json: points: a trajectory needs at least 2 points"),
    ("validate", "truncated JSON", &["validate", "{repo}/scenes/pick/sphere.toml", "in/cut_plan.json"],
     "in/cut_plan.json: not JSON: EOF while parsing a string at line 1 column 44"),
    ("validate", "negative margin", &["validate", "{repo}/scenes/pick/sphere.toml", "in/plan.json", "--margin=-1"],
     "--margin -1: need a safety margin in metres in [0, 1)"),
    ("simulate", "zero friction", &["simulate", "{repo}/scenes/pick/sphere.toml", "--friction", "0", "--viz", "out/s.png"],
     "friction = 0: need a friction coefficient in (0, 5]"),
    ("simulate", "negative mass scale", &["simulate", "{repo}/scenes/pick/sphere.toml", "in/plan.json", "--mass-scale=-1"],
     "mass_scale = -1: need a factor in (0, 100]"),
    ("simulate", "plan for another robot", &["simulate", "{repo}/scenes/pick/sphere.toml", "in/other_robot.json", "--html", "out/s.html"],
     "in/other_robot.json: joint_names [\"j1\", \"j2\", \"j3\", \"j4\", \"j5\", \"j6\"] are not the robot's [\"m1n6s200_joint_1\", \"m1n6s200_joint_2\", \"m1n6s200_joint_3\", \"m1n6s200_joint_4\", \"m1n6s200_joint_5\", \"m1n6s200_joint_6\"]"),
    ("simulate", "trace into a missing folder", &["simulate", "{repo}/scenes/pick/sphere.toml", "--trace", "out/nodir/t.csv"],
     "out/nodir/t.csv: the folder out/nodir does not exist"),
    ("simulate", "not a TOML file", &["simulate", "in/scan.xyz"],
     "in/scan.xyz: not a TOML scene file: line 1, column 6: expected `.`, `=`"),
    ("intent", "a word in a number column", &["intent", "--grasps", "in/detect.json", "--poses", "in/badposes.csv"],
     "in/badposes.csv:3: y: \"abc\" is not a number"),
    ("intent", "missing quaternion columns", &["intent", "--grasps", "in/detect.json", "--poses", "in/hdr.csv"],
     "in/hdr.csv:1: missing column \"qx\" (header must name t,x,y,z,qx,qy,qz,qw)"),
    ("intent", "time going back", &["intent", "--grasps", "in/detect.json", "--poses", "in/backwards.csv"],
     "in/backwards.csv:3: t = 0.1 is before the previous row's 0.2: time must not go back"),
    ("intent", "grasps file that is not detect's output", &["intent", "--grasps", "in/plan.json", "--poses", "in/backwards.csv"],
     "in/plan.json: objects: expected the output of `primgrasp detect --json`"),
    ("eval", "no catalogue entry of that name", &["eval", "grasps", "--only", "nosuch"],
     "--only \"nosuch\": no catalogue entry matches"),
    ("eval", "--against: no such program", &["eval", "segment", "in/scan.pcd", "--against", "in/nosuch"],
     "--against in/nosuch: cannot run it: No such file or directory (os error 2)"),
    ("eval", "--against: the program fails", &["eval", "segment", "in/scan.pcd", "--against", "in/fails.sh"],
     "--against in/fails.sh on in/scan.pcd: exited with exit status: 3 (cannot load in/scan.pcd)"),
    ("eval", "--against: output without indices", &["eval", "segment", "in/scan.pcd", "--against", "in/noindices.sh"],
     "--against in/noindices.sh on in/scan.pcd: objects[0] has no `indices` array (pass --indices)"),
    ("eval", "--against: an index past the cloud", &["eval", "segment", "in/scan.pcd", "--against", "in/pastend.sh"],
     "--against in/pastend.sh on in/scan.pcd: objects[0].indices[1] = 99999999: not a point index of a cloud of 307200 points"),
    ("eval", "zero soak scenes", &["eval", "soak", "--scenes", "0"],
     "--scenes must be at least 1"),
    ("eval", "a soak replayed with no friction", &["eval", "soak", "--simulate", "--friction", "-0.1", "--save-misses", "out/misses"],
     "friction = -0.1: need a friction coefficient in (0, 5]"),
    ("bench", "zero runs", &["bench", "pick", "--runs", "0"],
     "--runs must be at least 1"),
    ("render", "not a TOML file", &["render", "in/scan.xyz", "--viz", "out/r.png"],
     "in/scan.xyz: not a TOML scene file: line 1, column 6: expected `.`, `=`"),
];

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// Every file under `dir`, relative to it.
fn files(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p.clone());
            }
            out.insert(p.strip_prefix(dir).unwrap().to_path_buf());
        }
    }
    out
}

/// A PCD (ascii, x y z) of `n` points from a fixed linear congruential sequence, spread through
/// a 0.6 m box 0.6-1.2 m in front of the camera: no plane holds 1000 of them.
fn scattered_points(n: usize) -> String {
    let mut s = 12345u64;
    let mut u = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut text = format!(
        "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA ascii\n"
    );
    for _ in 0..n {
        let (x, y, z) = (u() * 0.6 - 0.3, u() * 0.6 - 0.3, 0.6 + u() * 0.6);
        text += &format!("{x:.6} {y:.6} {z:.6}\n");
    }
    text
}

/// The inputs every case reads, in `dir/in`.
fn fixtures(dir: &Path) {
    let i = dir.join("in");
    std::fs::create_dir_all(&i).unwrap();
    std::fs::create_dir_all(dir.join("out")).unwrap();
    let w = |name: &str, text: &[u8]| std::fs::write(i.join(name), text).unwrap();
    let pcd = |fields: &str| format!("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n{fields}");
    w(
        "trunc.pcd",
        format!(
            "{}WIDTH 10\nHEIGHT 1\nPOINTS 10\nDATA binary\n\0\0\0\0",
            pcd("")
        )
        .as_bytes(),
    );
    w(
        "bad.pcd",
        pcd("WIDTH 2\nHEIGHT 2\nPOINTS 5\nDATA ascii\n").as_bytes(),
    );
    w(
        "empty.pcd",
        pcd("WIDTH 0\nHEIGHT 1\nPOINTS 0\nDATA ascii\n").as_bytes(),
    );
    w(
        "nan.pcd",
        pcd("WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\nnan nan nan\nnan nan nan\n").as_bytes(),
    );
    w("noplane.pcd", scattered_points(3000).as_bytes());
    w(
        "bad.ply",
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n0\n",
    );
    w("scan.xyz", b"hello");
    // Segmenters for `eval segment --against` that break its contract.
    for (name, body) in [
        ("fails.sh", "echo \"cannot load $2\" >&2; exit 3"),
        ("noindices.sh", "echo '{\"objects\": [{\"n_points\": 3}]}'"),
        (
            "pastend.sh",
            "echo '{\"objects\": [{\"indices\": [0, 99999999]}]}'",
        ),
    ] {
        w(name, format!("#!/bin/sh\n{body}\n").as_bytes());
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(i.join(name), std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    w("poses.json", br#"[{"position": [0.3, 0]}]"#);
    // ROS 2 recordings of PointCloud2 messages (four points each): two on one topic; one on
    // each of two topics; and the first one cut in half.
    {
        use primgrasp_cloud::recording::write_recording_bytes;
        use primgrasp_cloud::ros::{Encoding, Header};
        let c = primgrasp_cloud::Cloud::from_points(vec![[0.0, 0.0, 1.0]; 4]);
        let h = Header::at(1_700_000_000_000_000_000, "camera_depth_optical_frame");
        let two = [c.clone(), c.clone()];
        let rec =
            write_recording_bytes(&[("/camera/depth/points", &two)], &h, Encoding::Cdr).unwrap();
        w("rec.mcap", &rec);
        w("cut.mcap", &rec[..rec.len() / 2]);
        let one = [c];
        w(
            "two.mcap",
            &write_recording_bytes(
                &[
                    ("/camera/left/points", &one),
                    ("/camera/right/points", &one),
                ],
                &h,
                Encoding::Cdr,
            )
            .unwrap(),
        );
    }
    // ROS 1 bags of the same messages: stored; cut inside its chunk; bz2 with a false size.
    {
        use primgrasp_cloud::bag::{write_bag_bytes, BagMessage, Compression};
        use primgrasp_cloud::ros::{encode_pointcloud2, Encoding, Header};
        let c = primgrasp_cloud::Cloud::from_points(vec![[0.0, 0.0, 1.0]; 4]);
        let msgs: Vec<BagMessage<'_>> = (0..2u64)
            .map(|k| {
                let t = 1_700_000_000_000_000_000 + k * 100_000_000;
                let h = Header::at(t as i128, "camera_depth_optical_frame");
                BagMessage::pointcloud2(
                    "/camera/depth/points",
                    encode_pointcloud2(&c, &h, Encoding::Ros1),
                    t,
                )
            })
            .collect();
        let rec = write_bag_bytes(&msgs, Compression::None).unwrap();
        w("rec.bag", &rec);
        w("cut.bag", &rec[..4200]);
        let mut lie = write_bag_bytes(&msgs, Compression::Bz2).unwrap();
        let at = lie.windows(5).position(|w| w == b"size=").unwrap() + 5;
        let size = u32::from_le_bytes(lie[at..at + 4].try_into().unwrap());
        lie[at..at + 4].copy_from_slice(&(size + 1).to_le_bytes());
        w("lie.bag", &lie);
    }
    // A ROS 2 bag's SQLite storage cut to its first page and a half; a folder of other files.
    {
        use primgrasp_cloud::ros::{encode_pointcloud2, Encoding, Header};
        let c = primgrasp_cloud::Cloud::from_points(vec![[0.0, 0.0, 1.0]; 4]);
        let h = Header::at(1_700_000_000_000_000_000, "camera_depth_optical_frame");
        let m = encode_pointcloud2(&c, &h, Encoding::Cdr);
        let db = primgrasp_cloud::rosbag2::write_db3_bytes(&[(
            "/camera/depth/points",
            "sensor_msgs/msg/PointCloud2",
            &m,
            1,
        )])
        .unwrap();
        w("cut.db3", &db[..6144]);
        std::fs::create_dir_all(i.join("notabag")).unwrap();
        std::fs::write(i.join("notabag/readme.txt"), "not a bag").unwrap();
    }
    let mico = repo().join("robots/mico");
    let urdf = std::fs::read_to_string(mico.join("mico.urdf")).unwrap();
    let config = std::fs::read_to_string(mico.join("robot.toml")).unwrap();
    std::fs::create_dir_all(i.join("badrobot")).unwrap();
    std::fs::write(i.join("badrobot/mico.urdf"), &urdf).unwrap();
    std::fs::write(i.join("badrobot/robot.toml"), "name = 3\n").unwrap();
    std::fs::create_dir_all(i.join("badurdf")).unwrap();
    std::fs::write(i.join("badurdf/robot.toml"), &config).unwrap();
    std::fs::write(
        i.join("badurdf/mico.urdf"),
        urdf.replace("m1n6s200_joint_3", "m1n6s200_joint_X"),
    )
    .unwrap();
    let obj = |body: &str| format!("[[objects]]\n{body}");
    w(
        "zero.toml",
        obj("kind = \"box\"\nposition = [0.4, 0.0]\nsize = [0.1, 0.0, 0.1]\n").as_bytes(),
    );
    w(
        "pyr.toml",
        obj("kind = \"pyramid\"\nposition = [0.4, 0.0]\n").as_bytes(),
    );
    w(
        "badpose.toml",
        b"[cloud]\npath = \"scan.pcd\"\ncamera_pose = [1, 2]\n",
    );
    w(
        "badseed.toml",
        b"[cloud]\nsynth = \"pyr.toml\"\nseed = -1\n",
    );
    w(
        "unk.toml",
        obj("kind = \"box\"\nposition = [0.4, 0.0]\nsize = [0.1, 0.1, 0.1]\ncolour = 3\n")
            .as_bytes(),
    );
    w(
        "badposes.csv",
        b"t,x,y,z,qx,qy,qz,qw\n0,0.2,0,0.4,0,0,0,1\n0.1,0.25,abc,0.38,0,0,0,1\n",
    );
    w("hdr.csv", b"t,x,y,z\n0,0.2,0,0.4\n");
    w(
        "backwards.csv",
        b"t,x,y,z,qx,qy,qz,qw\n0.2,0.2,0,0.4,0,0,0,1\n0.1,0.25,0,0.38,0,0,0,1\n",
    );
    // A real scan and a real plan, and plans broken one field at a time.
    run_ok(bin().current_dir(dir).args([
        "synth",
        "--builtin",
        "default",
        "--out",
        "in/scan.pcd",
        "--quiet",
    ]));
    let det = run_ok(
        bin()
            .current_dir(dir)
            .args(["detect", "in/scan.pcd", "--json", "--quiet"]),
    );
    w("detect.json", &det.stdout);
    let sphere = repo().join("scenes/pick/sphere.toml");
    run_ok(bin().current_dir(dir).arg("pick").arg(&sphere).args([
        "--out",
        "in/plan.json",
        "--quiet",
    ]));
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(i.join("plan.json")).unwrap()).unwrap();
    let broken = |name: &str, f: &dyn Fn(&mut serde_json::Value)| {
        let mut p = plan.clone();
        f(&mut p);
        w(name, serde_json::to_string(&p).unwrap().as_bytes());
    };
    broken("other_robot.json", &|p| {
        p["joint_names"] = serde_json::json!(["j1", "j2", "j3", "j4", "j5", "j6"]);
    });
    broken("nan_plan.json", &|p| {
        p["points"][3]["positions"][1] = serde_json::Value::Null
    });
    broken("time_plan.json", &|p| {
        p["points"][5]["time_from_start"] = p["points"][4]["time_from_start"].clone();
    });
    broken("short_plan.json", &|p| {
        p["points"][0]["positions"].as_array_mut().unwrap().pop();
    });
    broken("empty_plan.json", &|p| p["points"] = serde_json::json!([]));
    // A file cut short inside a joint name.
    w(
        "cut_plan.json",
        br#"{"joint_names": ["m1n6s200_joint_1", "m1n6s2"#,
    );
}

#[test]
fn every_bad_input_gets_its_one_sentence_exit_1_and_no_file() {
    let dir = temp_dir("bad-input");
    fixtures(&dir);
    let root = repo().display().to_string();
    let before = files(&dir);
    let mut wrong = Vec::new();
    for (cmd, what, args, msg) in CASES {
        let args: Vec<String> = args.iter().map(|a| a.replace("{repo}", &root)).collect();
        let want = format!("error: {}", msg.replace("{repo}", &root));
        let out = bin().current_dir(&dir).args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        let problem = if out.status.code() != Some(1) {
            Some(format!("exit status {:?}, not 1", out.status.code()))
        } else if err.contains("panicked") {
            Some("panicked".into())
        } else if errors.len() != 1 || err.lines().last() != Some(want.as_str()) {
            Some(format!(
                "stderr ends {:?}",
                err.lines().last().unwrap_or("")
            ))
        } else if files(&dir) != before {
            let now = files(&dir);
            Some(format!(
                "wrote {:?}",
                now.difference(&before).collect::<Vec<_>>()
            ))
        } else {
            None
        };
        if let Some(p) = problem {
            wrong.push(format!("{cmd} ({what}): {args:?}: {p}\n    want {want:?}"));
        }
    }
    assert!(
        wrong.is_empty(),
        "{} of {} cases:\n{}",
        wrong.len(),
        CASES.len(),
        wrong.join("\n")
    );
}

#[test]
fn the_readme_lists_every_bad_input() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    assert!(CASES.len() >= 30, "the contract promises at least 30 cases");
    let commands: BTreeSet<&str> = CASES.iter().map(|c| c.0).collect();
    for c in [
        "segment", "detect", "feasible", "ik", "synth", "pick", "validate", "simulate", "intent",
        "eval", "bench", "render",
    ] {
        assert!(commands.contains(c), "no bad-input case for {c}");
    }
    let missing: Vec<&str> = CASES
        .iter()
        .map(|c| c.3)
        .filter(|m| !readme.contains(&m.replace("{repo}/", "")))
        .collect();
    assert!(
        missing.is_empty(),
        "README.md's Bad input table lacks {missing:#?}"
    );
}
