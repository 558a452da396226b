//! ROS recordings: a synthetic scan recorded as sensor_msgs/PointCloud2 messages in an MCAP
//! file (ROS 2's CDR and ROS 1's serialization) or a ROS 1 bag (stored, bz2 and lz4 chunks)
//! gives `detect` and `pick` exactly what the same scan as a PCD gives.

use crate::common::{bin, pose_arg, run_json, run_ok, synth, temp_dir};
use primgrasp_cloud::bag::{write_bag_bytes, BagMessage, Compression};
use primgrasp_cloud::recording::write_recording_bytes;
use primgrasp_cloud::ros::{encode_pointcloud2, Encoding, Header};

#[test]
fn a_recorded_scan_detects_and_picks_as_its_pcd_does() {
    let dir = temp_dir("recording");
    let repo = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scene = repo.join("scenes/four_objects.toml");
    let (pcd, truth) = synth(&dir, &[scene.to_str().unwrap(), "--seed", "3"]);
    let scan = primgrasp_cloud::io::read_cloud(&pcd).unwrap();
    // The second message on the topic is the scan; the first an empty frame before it.
    let empty = primgrasp_cloud::Cloud::from_points(Vec::new());
    let h = Header::at(1_700_000_000_000_000_000, "camera_depth_optical_frame");
    let pose = pose_arg(&truth);
    let from_pcd = run_json(
        bin()
            .current_dir(&repo)
            .args(["detect", "--json", "--camera-pose", &pose])
            .arg(&pcd),
    );
    for (enc, name) in [(Encoding::Cdr, "ros2.mcap"), (Encoding::Ros1, "ros1.mcap")] {
        let clouds = [empty.clone(), scan.clone()];
        let bytes = write_recording_bytes(&[("/camera/depth/points", &clouds)], &h, enc).unwrap();
        let rec = dir.join(name);
        std::fs::write(&rec, bytes).unwrap();
        let from_rec = run_json(
            bin()
                .current_dir(&repo)
                .args(["detect", "--json", "--message", "1", "--camera-pose", &pose])
                .arg(&rec),
        );
        assert_eq!(from_rec["objects"], from_pcd["objects"], "{name}");
        assert_eq!(from_rec["objects"].as_array().unwrap().len(), 4, "{name}");
        // The empty frame is named, not segmented.
        let o = bin().arg("detect").arg(&rec).output().unwrap();
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.trim_end().ends_with("the cloud has no points"),
            "{name}: {err}"
        );
    }
    for compression in [Compression::None, Compression::Bz2, Compression::Lz4] {
        let msgs: Vec<BagMessage<'_>> = [&empty, &scan]
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let t = 1_700_000_000_000_000_000 + k as u64 * 100_000_000;
                let h = Header::at(t as i128, "camera_depth_optical_frame");
                BagMessage::pointcloud2(
                    "/camera/depth/points",
                    encode_pointcloud2(c, &h, Encoding::Ros1),
                    t,
                )
            })
            .collect();
        let name = format!("{compression:?}.bag");
        let rec = dir.join(&name);
        std::fs::write(&rec, write_bag_bytes(&msgs, compression).unwrap()).unwrap();
        let from_rec = run_json(
            bin()
                .current_dir(&repo)
                .args(["detect", "--json", "--message", "1", "--camera-pose", &pose])
                .arg(&rec),
        );
        assert_eq!(from_rec["objects"], from_pcd["objects"], "{name}");
    }
    // pick --cloud plans from the recording as from the PCD.
    let out = |f: &str| dir.join(f);
    for (cloud, plan) in [
        (pcd.clone(), "a.json"),
        (dir.join("ros2.mcap"), "b.json"),
        (dir.join("Bz2.bag"), "c.json"),
    ] {
        let mut c = bin();
        c.current_dir(&repo)
            .args([
                "pick",
                "--quiet",
                "--seed",
                "1",
                "--camera-pose",
                &pose,
                "--cloud",
            ])
            .arg(&cloud)
            .arg("--out")
            .arg(out(plan));
        if cloud.extension().is_some_and(|e| e == "mcap" || e == "bag") {
            c.args(["--message", "1"]);
        }
        run_ok(&mut c);
    }
    let a: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out("a.json")).unwrap()).unwrap();
    let b: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out("b.json")).unwrap()).unwrap();
    assert_eq!(a["points"], b["points"]);
    let c: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out("c.json")).unwrap()).unwrap();
    assert_eq!(a["points"], c["points"]);
}

/// `--camera-pose tf`: the camera's pose from the recording's `/tf_static` (and `/tf`), as a ROS
/// user records it: the MICO's `root` → `camera_link` → `camera_depth_optical_frame`.
#[test]
fn the_camera_pose_comes_from_the_recordings_tf() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use primgrasp_cloud::tf::{encode_tf_message, TransformStamped};
    let dir = temp_dir("recording-tf");
    let repo = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let scene = repo.join("scenes/four_objects.toml");
    let (pcd, truth) = synth(&dir, &[scene.to_str().unwrap(), "--seed", "3"]);
    let scan = primgrasp_cloud::io::read_cloud(&pcd).unwrap();
    let v: Vec<f64> = truth["base_from_camera"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let (base_from_optical, _) = primgrasp_cloud::frames::pose_from_xyz_xyzw(
        "truth",
        [v[0], v[1], v[2]],
        [v[3], v[4], v[5], v[6]],
    )
    .unwrap();
    // A camera_link (x forward, REP-103) and the optical frame under it (z forward), as a
    // RealSense or Kinect driver publishes them: root_from_link · link_from_optical = truth.
    let link_from_optical = Isometry3::from_parts(
        Translation3::new(0.0, 0.015, 0.0),
        UnitQuaternion::from_euler_angles(
            -std::f64::consts::FRAC_PI_2,
            0.0,
            -std::f64::consts::FRAC_PI_2,
        ),
    );
    let root_from_link = base_from_optical * link_from_optical.inverse();
    let stamp = 1_700_000_000_000_000_000u64;
    let h = |frame: &str| Header::at(stamp as i128, frame);
    let tf_static = encode_tf_message(
        &[
            TransformStamped {
                header: h("root"),
                child_frame_id: "camera_link".into(),
                transform: root_from_link,
            },
            TransformStamped {
                header: h("camera_link"),
                child_frame_id: "camera_depth_optical_frame".into(),
                transform: link_from_optical,
            },
        ],
        Encoding::Ros1,
    );
    let tf_type = |topic: &'static str, data: Vec<u8>| BagMessage {
        topic,
        type_name: "tf2_msgs/TFMessage",
        md5sum: "94810edda583a504dfda3829e70d7eec",
        definition: "geometry_msgs/TransformStamped[] transforms\n",
        data: std::borrow::Cow::Owned(data),
        time_ns: stamp,
    };
    let cloud_msg = BagMessage::pointcloud2(
        "/camera/depth/points",
        encode_pointcloud2(&scan, &h("camera_depth_optical_frame"), Encoding::Ros1),
        stamp,
    );
    let bag = dir.join("with_tf.bag");
    std::fs::write(
        &bag,
        write_bag_bytes(
            &[tf_type("/tf_static", tf_static), cloud_msg],
            Compression::Lz4,
        )
        .unwrap(),
    )
    .unwrap();
    let detect = |pose: &str| {
        run_json(
            bin()
                .current_dir(&repo)
                .args(["detect", "--json", "--camera-pose", pose])
                .arg(&bag),
        )
    };
    let given = detect(&pose_arg(&truth));
    let from_tf = detect("tf");
    let objects = |j: &serde_json::Value| j["objects"].as_array().unwrap().clone();
    assert_eq!(objects(&from_tf).len(), 4);
    assert_eq!(objects(&from_tf).len(), objects(&given).len());
    // The same objects and grasps, to rounding: the chain's product differs from the pose given
    // in the last bits, which moves a grasp by about a micrometre.
    for (a, b) in objects(&from_tf).iter().zip(&objects(&given)) {
        assert_eq!(a["primitive"], b["primitive"]);
        let ga = a["grasps"].as_array().unwrap();
        let gb = b["grasps"].as_array().unwrap();
        assert_eq!(ga.len(), gb.len());
        for (x, y) in ga.iter().zip(gb) {
            for k in 0..3 {
                let (p, q) = (
                    x["position"][k].as_f64().unwrap(),
                    y["position"][k].as_f64().unwrap(),
                );
                assert!((p - q).abs() < 1e-4, "{p} vs {q}");
            }
        }
    }
    // tf:FRAME names another frame; one the recording lacks is named with the frames it has.
    let o = bin()
        .current_dir(&repo)
        .args(["detect", "--camera-pose", "tf:base_link"])
        .arg(&bag)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.trim_end().ends_with(&format!(
            "{}: --camera-pose tf: no /tf or /tf_static chain from base_link to camera_depth_optical_frame (the recording's frames: camera_depth_optical_frame (parent camera_link), camera_link (parent root))",
            bag.display()
        )),
        "{err}"
    );
    // pick --cloud takes it too.
    let plan = dir.join("plan.json");
    run_ok(
        bin()
            .current_dir(&repo)
            .args([
                "pick",
                "--quiet",
                "--seed",
                "1",
                "--camera-pose",
                "tf",
                "--cloud",
            ])
            .arg(&bag)
            .arg("--out")
            .arg(&plan),
    );
    let p: serde_json::Value = serde_json::from_slice(&std::fs::read(&plan).unwrap()).unwrap();
    assert!(!p["points"].as_array().unwrap().is_empty());
    // So does a pick scene file, `[cloud] camera_pose = "tf"`: the grasp it plans is the one the
    // true pose gives, to rounding.
    let scene_plan = |pose: &str, name: &str| {
        let scene = dir.join(format!("{name}.toml"));
        std::fs::write(
            &scene,
            format!(
                "[robot]\nconfig = {:?}\n\n[cloud]\npath = \"with_tf.bag\"\ncamera_pose = {pose}\n\n[planner]\nseed = 1\n",
                repo.join("robots/mico").display().to_string()
            ),
        )
        .unwrap();
        let out = dir.join(format!("{name}.json"));
        run_ok(
            bin()
                .args(["pick", "--quiet"])
                .arg(&scene)
                .arg("--out")
                .arg(&out),
        );
        let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        j["grasp"].clone()
    };
    let v: Vec<String> = truth["base_from_camera"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.to_string())
        .collect();
    let from_tf = scene_plan("\"tf\"", "from_tf");
    let given = scene_plan(&format!("[{}]", v.join(", ")), "given");
    assert_eq!(from_tf["label"], given["label"]);
    assert_eq!(from_tf["object_id"], given["object_id"]);
    for k in 0..3 {
        let (a, b) = (
            from_tf["position"][k].as_f64().unwrap(),
            given["position"][k].as_f64().unwrap(),
        );
        assert!((a - b).abs() < 1e-4, "{a} vs {b}");
    }
    // A synth scene has its own pose; "tf" there is named.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        format!(
            "[cloud]\nsynth = {:?}\ncamera_pose = \"tf\"\n",
            scene.display().to_string()
        ),
    )
    .unwrap();
    let o = bin()
        .args(["pick", "--quiet"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.join("bad.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "{}: cloud.camera_pose = \"tf\" reads a recording's /tf; a synth scene carries its own camera pose",
            bad.display()
        )),
        "{err}"
    );
    assert!(!dir.join("bad.json").exists());
}
