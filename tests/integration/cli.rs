//! The `primgrasp` binary: JSON contract, exit codes and error messages.
use crate::common::{bin, pose_arg, run_json, synth, temp_dir};

#[test]
fn segment_json_has_the_contract_fields_in_the_base_frame() {
    let dir = temp_dir("cli-json");
    let (pcd, truth) = synth(&dir, &["--builtin", "primitives", "--seed", "2"]);
    let j = run_json(bin().arg("segment").arg(&pcd).args([
        "--camera-pose",
        &pose_arg(&truth),
        "--json",
        "--indices",
    ]));
    let plane = &j["support_plane"];
    assert!(plane["normal"][2].as_f64().unwrap() > 0.999);
    assert!(plane["offset"].as_f64().unwrap().abs() < 0.003);
    assert!(plane["inliers"].as_u64().unwrap() > 50_000);
    let objects = j["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 4);
    for o in objects {
        assert!(o["id"].is_u64() && o["num_points"].as_u64().unwrap() > 100);
        assert_eq!(o["centroid"].as_array().unwrap().len(), 3);
        assert_eq!(
            o["indices"].as_array().unwrap().len() as u64,
            o["num_points"].as_u64().unwrap()
        );
    }
    for k in ["plane", "clustering", "total"] {
        assert!(j["timings_ms"][k].is_number(), "timings_ms.{k}");
    }
    assert_eq!(j["frame"]["frame_id"], "base");
    // Without --indices there are none.
    let out = bin()
        .arg("segment")
        .arg(&pcd)
        .args(["--camera-pose", &pose_arg(&truth), "--json"])
        .output()
        .unwrap();
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(j["objects"][0].get("indices").is_none());
}

fn fails_with(args: &[&str], want: &str) {
    let out = bin().args(args).output().unwrap();
    assert!(!out.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(want),
        "{args:?}: stderr {err:?} lacks {want:?}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_input_gets_one_clear_sentence_and_a_nonzero_exit() {
    let dir = temp_dir("cli-bad");
    let missing = dir.join("nope.pcd");
    fails_with(
        &["segment", missing.to_str().unwrap()],
        "nope.pcd: No such file",
    );
    let trunc = dir.join("trunc.pcd");
    std::fs::write(&trunc, "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 10\nHEIGHT 1\nPOINTS 10\nDATA binary\n\0\0\0\0").unwrap();
    fails_with(&["segment", trunc.to_str().unwrap()], "trunc.pcd: byte 79: truncated binary data: 10 points of 12 bytes need 120 bytes, the file has 4");
    let bad = dir.join("bad.pcd");
    std::fs::write(
        &bad,
        "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 5\nDATA ascii\n",
    )
    .unwrap();
    fails_with(
        &["segment", bad.to_str().unwrap()],
        "bad.pcd: line 6: POINTS 5 ≠ WIDTH 2 × HEIGHT 2 = 4",
    );
    let empty = dir.join("empty.pcd");
    std::fs::write(
        &empty,
        "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 0\nHEIGHT 1\nPOINTS 0\nDATA ascii\n",
    )
    .unwrap();
    // One check in the shared loader, for every command that reads a cloud.
    let e = empty.to_str().unwrap();
    let pose = "0,0,1,0,0,0,1";
    for args in [
        vec!["segment", e],
        vec!["detect", e],
        vec!["feasible", e, "--camera-pose", pose],
        vec!["pick", "--cloud", e, "--camera-pose", pose],
    ] {
        fails_with(&args, "empty.pcd: the cloud has no points");
    }
    let (pcd, _) = synth(&dir, &[]);
    fails_with(
        &[
            "segment",
            pcd.to_str().unwrap(),
            "--camera-pose",
            "0,0,1,0,0,0,3",
        ],
        "invalid --camera-pose: quaternion (x y z w) = (0, 0, 0, 3) has norm 3.000000",
    );
    fails_with(
        &["segment", pcd.to_str().unwrap(), "--camera-pose", "0,0,1"],
        "expected 7 numbers",
    );
    fails_with(
        &["segment", pcd.to_str().unwrap(), "--cluster-tol", "-1"],
        "invalid parameter cluster tolerance = -1",
    );
    fails_with(
        &["synth", "--builtin", "nosuch", "--out", "x.pcd"],
        "unknown built-in scene \"nosuch\"",
    );
    let scene = dir.join("s.toml");
    std::fs::write(
        &scene,
        "[[objects]]\nkind = \"box\"\nposition = [0.4, 0.0]\nsize = [0.1, 0.0, 0.1]\n",
    )
    .unwrap();
    fails_with(
        &["synth", scene.to_str().unwrap(), "--out", "x.pcd"],
        "objects[0].size[1]: 0 is not a size in metres",
    );
}

#[test]
fn a_failed_write_leaves_no_partial_file() {
    let dir = temp_dir("cli-atomic");
    let target = dir.join("no/such/dir/scan.pcd");
    fails_with(&["synth", "--out", target.to_str().unwrap()], "scan.pcd");
    assert!(!target.exists());
    let leftovers: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn every_scene_file_renders_and_segments_to_its_object_count() {
    let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let mut n = 0;
    for e in std::fs::read_dir(&scenes).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let spec = primgrasp_synth::SceneSpec::read(&p).unwrap();
        let scan = primgrasp_synth::render(&spec, 0).unwrap();
        let s = primgrasp_segment::segment(
            &scan.cloud,
            Some(&scan.base_from_camera),
            &Default::default(),
        )
        .unwrap();
        assert_eq!(s.objects.len(), spec.objects.len(), "{}", p.display());
        n += 1;
    }
    assert!(n >= 1, "scenes/ holds scene files");
}

/// The splits beyond the paper are on by default and each has a switch back to the paper's
/// clusters: test31's can on the tin (split by the stack split and, without it, by the concave
/// crease where the can stands on the tin: `--no-split-stacked --no-split-concave` restore the
/// paper's two clusters, segment and detect) and test38's can against the tin
/// (`--no-split-touching`, detect).
#[test]
fn the_split_switches_restore_the_paper_s_clusters() {
    let (Some(t31), Some(t38)) = (
        crate::common::shared_cloud("test31.pcd"),
        crate::common::shared_cloud("test38.pcd"),
    ) else {
        return;
    };
    let count = |args: &[&str], cloud: &std::path::Path| {
        let j = run_json(bin().args(args).arg(cloud).arg("--json"));
        j["objects"].as_array().unwrap().len()
    };
    assert_eq!(count(&["segment"], &t31), 3);
    assert_eq!(count(&["segment", "--no-split-stacked"], &t31), 3);
    assert_eq!(count(&["segment", "--no-split-concave"], &t31), 3);
    assert_eq!(
        count(
            &["segment", "--no-split-stacked", "--no-split-concave"],
            &t31
        ),
        2
    );
    assert_eq!(
        count(
            &[
                "detect",
                "--no-split-stacked",
                "--no-split-concave",
                "--no-split-touching"
            ],
            &t31
        ),
        2
    );
    assert_eq!(count(&["detect"], &t38), 3);
    assert_eq!(count(&["detect", "--no-split-touching"], &t38), 2);
    assert_eq!(count(&["segment"], &t38), 2);
}

/// Piped into a reader that stops early (`primgrasp segment scan.pcd | head -1`), the command
/// ends quietly with SIGPIPE's status (141), as Unix tools do: no panic, no backtrace.
#[test]
fn a_closed_stdout_pipe_ends_the_command_quietly() {
    use std::process::Stdio;
    let dir = temp_dir("cli-pipe");
    let (pcd, _) = synth(&dir, &[]);
    let mut child = bin()
        .arg("segment")
        .arg(&pcd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the read end before the command prints.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(141), "{err}");
}

/// `bench segment` times depth PNGs too (a stereo camera's, `../shared/data/depth/uoc_demo`),
/// given their intrinsics; without them it says so once, naming the file and the flag.
#[test]
fn bench_segment_times_a_depth_png_given_its_intrinsics() {
    let Some(shared) = crate::common::shared_dir() else {
        crate::common::skip_without_shared("bench segment on a stereo depth PNG");
        return;
    };
    let png = shared.join("data/depth/uoc_demo/000000-depth.png");
    let k = "612.937,613.173,322.549,248.158";
    let j = run_json(
        bin()
            .args([
                "bench",
                "segment",
                "--runs",
                "1",
                "--json",
                "--intrinsics",
                k,
            ])
            .arg(&png),
    );
    // Ten objects stand on the table in the frame's colour image.
    let objects = j["objects"].as_u64().unwrap();
    assert!((8..=14).contains(&objects), "{j}");
    assert!(j["total_ms"].as_f64().unwrap() > 0.0);
    let out = bin()
        .args(["bench", "segment", "--runs", "1"])
        .arg(&png)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let last = err.lines().last().unwrap_or("");
    assert!(!out.status.success());
    assert_eq!(last.matches("error:").count(), 1, "{err}");
    assert!(last.contains("--intrinsics"), "{err}");
}

/// OMPL (with Boost and its other libraries) is loaded by the commands that plan, when they
/// plan, not at every start: the dynamic linker's own log (glibc's `LD_DEBUG=libs`) shows
/// `detect` never looking for it, and `pick` loading it.
#[test]
fn only_the_commands_that_plan_load_ompl() {
    let dir = temp_dir("cli-lazy-ompl");
    let (pcd, truth) = synth(&dir, &["--builtin", "primitives", "--seed", "2"]);
    let loads_ompl = |cmd: &mut std::process::Command| -> bool {
        let out = cmd.env("LD_DEBUG", "libs").output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let log = String::from_utf8_lossy(&out.stderr);
        assert!(
            log.contains("find library=libc.so"),
            "no dynamic linker log: LD_DEBUG=libs is glibc's"
        );
        log.contains("libompl.so")
    };
    let pose = pose_arg(&truth);
    assert!(!loads_ompl(bin().arg("detect").arg(&pcd).args([
        "--camera-pose",
        &pose,
        "--quiet"
    ])));
    assert!(!loads_ompl(bin().arg("--version")));
    assert!(loads_ompl(
        bin()
            .args(["pick", "scenes/pick/sphere.toml", "--quiet", "--out"])
            .arg(dir.join("plan.json"))
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
    ));
}
