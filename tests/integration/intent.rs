//! Shared-control intent: straight paths to each grasp of a scene, and the CLI's contract.
use crate::common::{bin, run_json, temp_dir};
use nalgebra::{Isometry3, Translation3};
use primgrasp_grasp::intent::{nearest_equivalent, IntentParams, IntentTracker, Mode};
use primgrasp_synth::{render, SceneSpec};

/// Detect the built-in default scene and write `detect --json` to `dir`.
fn detect_json(dir: &std::path::Path) -> std::path::PathBuf {
    let pcd = dir.join("scan.pcd");
    let out = bin()
        .args(["synth", "--builtin", "default", "--out"])
        .arg(&pcd)
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let pose = text
        .lines()
        .find_map(|l| l.strip_prefix("camera pose: --camera-pose "))
        .unwrap()
        .to_string();
    let out = bin()
        .arg("detect")
        .arg(&pcd)
        .args(["--camera-pose", &pose, "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let f = dir.join("detect.json");
    std::fs::write(&f, &out.stdout).unwrap();
    f
}

#[test]
fn straight_min_jerk_paths_make_the_target_most_confident_before_60_percent() {
    let dir = temp_dir("intent-straight");
    let cands = primgrasp::intentcmd::read_grasps(&detect_json(&dir)).unwrap();
    assert!(cands.len() >= 4);
    let robot = primgrasp_robot::Robot::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/mico"
    )))
    .unwrap();
    let start = robot.arm.fk(&robot.named("Home").unwrap());
    let cs: Vec<_> = cands.iter().map(|c| c.candidate).collect();
    // Both trackers: the default (Bayesian) one settles on the target before 60 % of the path;
    // the paper's memoryless score later (66 % at worst, README "Shared-control intent"), so it
    // is held to 75 %, and on average it may not settle earlier than the Bayesian tracker.
    let mut mean_settle = Vec::new();
    for (mode, by) in [(Mode::Bayes, 0.6), (Mode::Paper, 0.75)] {
        let mut settles = Vec::new();
        for (target, c) in cs.iter().enumerate() {
            let goal_r = nearest_equivalent(&start.rotation, c);
            let mut t = IntentTracker::new(
                cs.clone(),
                IntentParams {
                    mode,
                    ..IntentParams::default()
                },
            )
            .unwrap();
            let n = 100;
            let mut best = Vec::new();
            for k in 0..=n {
                let tau = k as f64 / n as f64;
                let s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
                let p = start.translation.vector + (c.position - start.translation.vector) * s;
                let pose =
                    Isometry3::from_parts(Translation3::from(p), start.rotation.slerp(&goal_r, s));
                t.update(k as f64 * 0.05, &pose).unwrap();
                best.push(t.best());
            }
            let last_wrong = best.iter().rposition(|&b| b != target).map_or(0, |k| k + 1);
            assert!(
                (last_wrong as f64) < by * n as f64,
                "{mode:?}, target {target} ({}): settles only at {last_wrong} of {n}",
                cands[target].name
            );
            settles.push(last_wrong as f64 / n as f64);
        }
        mean_settle.push(settles.iter().sum::<f64>() / settles.len() as f64);
    }
    assert!(
        mean_settle[0] <= mean_settle[1],
        "the Bayesian tracker settles on average at {:.2} of the path, the paper score at {:.2}",
        mean_settle[0],
        mean_settle[1]
    );
}

#[test]
fn intent_cli_prints_confidence_and_table_six_and_names_bad_input() {
    let dir = temp_dir("intent-cli");
    let grasps = detect_json(&dir);
    let cands = primgrasp::intentcmd::read_grasps(&grasps).unwrap();
    let spec = SceneSpec::builtin("default").unwrap();
    let _ = render(&spec, 0).unwrap();
    let g = cands[0].candidate;
    let csv = dir.join("teleop.csv");
    let mut text = String::from("t,x,y,z,qx,qy,qz,qw\n");
    for k in 0..=40 {
        let s = k as f64 / 40.0;
        let p = nalgebra::Vector3::new(0.2, -0.2, 0.4) * (1.0 - s) + g.position * s;
        let q = g.rotation;
        text += &format!(
            "{},{},{},{},{},{},{},{}\n",
            k as f64 * 0.1,
            p.x,
            p.y,
            p.z,
            q.i,
            q.j,
            q.k,
            q.w
        );
    }
    std::fs::write(&csv, &text).unwrap();
    let j = run_json(
        bin()
            .args(["intent", "--json", "--grasps"])
            .arg(&grasps)
            .arg("--poses")
            .arg(&csv),
    );
    assert_eq!(j["final_index"], 0);
    assert_eq!(j["confidence"].as_array().unwrap().len(), 41);
    assert_eq!(
        j["confidence"][0].as_array().unwrap().len(),
        cands.len() + 1
    );
    assert!(j["table6"]["dT_cm"].as_f64().unwrap() < 0.1);
    for k in ["dR_deg", "dP_deg", "dY_deg"] {
        assert!(j["table6"][k].as_f64().unwrap() < 0.1, "{k}");
    }
    // Bad input, each named.
    let bad = |name: &str, body: &str, want: &[&str]| {
        let f = dir.join(name);
        std::fs::write(&f, body).unwrap();
        let out = bin()
            .args(["intent", "--grasps"])
            .arg(&grasps)
            .arg("--poses")
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!out.status.success(), "{name} should fail");
        for w in want {
            assert!(err.contains(w), "{name}: {err}");
        }
    };
    bad(
        "nocol.csv",
        "t,x,y,z,qx,qy,qz\n0,0,0,0,0,0,0\n",
        &["missing column", "qw"],
    );
    bad(
        "back.csv",
        "t,x,y,z,qx,qy,qz,qw\n1,0,0,0,0,0,0,1\n0.5,0,0,0,0,0,0,1\n",
        &["back.csv:3", "time must not go back"],
    );
    bad(
        "quat.csv",
        "t,x,y,z,qx,qy,qz,qw\n0,0,0,0,0,0,0,1.2\n",
        &["quat.csv:2", "norm"],
    );
    bad(
        "nan.csv",
        "t,x,y,z,qx,qy,qz,qw\n0,zero,0,0,0,0,0,1\n",
        &["nan.csv:2", "x"],
    );
    let empty = dir.join("empty.json");
    std::fs::write(&empty, r#"{"objects": []}"#).unwrap();
    let out = bin()
        .args(["intent", "--grasps"])
        .arg(&empty)
        .arg("--poses")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no grasps"));
}
