//! ROS recordings: a synthetic scan recorded as sensor_msgs/PointCloud2 messages in an MCAP
//! file (ROS 2's CDR and ROS 1's serialization) gives `detect` and `pick` exactly what the same
//! scan as a PCD gives.

use crate::common::{bin, pose_arg, run_json, run_ok, synth, temp_dir};
use primgrasp_cloud::recording::write_recording_bytes;
use primgrasp_cloud::ros::{Encoding, Header};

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
    // pick --cloud plans from the recording as from the PCD.
    let out = |f: &str| dir.join(f);
    for (cloud, plan) in [(pcd.clone(), "a.json"), (dir.join("ros2.mcap"), "b.json")] {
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
        if cloud.extension().is_some_and(|e| e == "mcap") {
            c.args(["--message", "1"]);
        }
        run_ok(&mut c);
    }
    let a: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out("a.json")).unwrap()).unwrap();
    let b: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out("b.json")).unwrap()).unwrap();
    assert_eq!(a["points"], b["points"]);
}
