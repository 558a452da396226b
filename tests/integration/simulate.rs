//! `primgrasp simulate` and the grasp timing it checks: every pick scene with ground truth is
//! held in physics; the plan's lift starts after the close robot.toml implies; the old 0.5 s
//! close lifts before the fingers arrive; bad input gets one sentence and writes nothing.
use crate::common::{bin, run_json, temp_dir};
use primgrasp::pickcmd::{run_pick, scene_input};
use std::path::{Path, PathBuf};

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes/pick")
        .join(name)
}

fn fails_with(args: &[&str], want: &str) {
    let out = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should fail");
    assert!(err.contains(want), "{args:?}: {err}");
    assert_eq!(
        err.lines().filter(|l| l.starts_with("error:")).count(),
        1,
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// `primgrasp pick SCENE` with its plan pointed into `dir`: it fails, writes no plan, and its
/// stderr says nothing can be picked; returns the stderr.
fn pick_fails(scene: &Path, dir: &Path) -> String {
    let out = bin()
        .arg("pick")
        .arg(scene)
        .arg("--out")
        .arg(dir.join("plan.json"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{err}");
    assert!(!dir.join("plan.json").exists());
    assert!(err.contains("nothing can be picked"), "{err}");
    err
}

#[test]
fn the_lift_starts_after_the_close_robot_toml_implies() {
    let (input, _) = scene_input(&scene("three_primitives.toml"), None).unwrap();
    let out = run_pick(&input, true).unwrap();
    let plan = out.plan.unwrap();
    let g = &input.gripper;
    let need = g.angle_at_gap(plan.grasp.width) / g.finger_speed + g.settle;
    assert!(
        plan.close_duration_s >= need - 1e-9,
        "{} < {need}",
        plan.close_duration_s
    );
    // The arm holds still from the close command to at least then.
    let hold = (need / plan.dt).floor() as usize;
    for i in plan.grasp_index..=plan.grasp_index + hold {
        assert_eq!(
            plan.points[i], plan.points[plan.grasp_index],
            "sample {i} moves"
        );
    }
    // plan.json says so.
    let json =
        serde_json::to_value(primgrasp::pickcmd::plan_json(&input.robot, &plan, false)).unwrap();
    let close = &json["gripper"][1];
    assert_eq!(close["command"], "close");
    let t = close["time_from_start"].as_f64().unwrap();
    let d = close["close_duration_s"].as_f64().unwrap();
    assert!((close["grip_established_s"].as_f64().unwrap() - (t + d)).abs() < 1e-6);
    assert!(d >= need - 1e-6);
}

#[test]
fn every_pick_scene_with_ground_truth_is_held_in_physics() {
    for name in [
        "three_primitives.toml",
        "four_objects.toml",
        "sphere.toml",
        "one_grasp_free.toml",
    ] {
        let j = run_json(
            bin()
                .args(["simulate", "--json", "--quiet"])
                .arg(scene(name)),
        );
        assert_eq!(j["outcome"], "held", "{name}: {}", j["detail"]);
        assert!(j["lift_height_m"].as_f64().unwrap() > 0.08, "{name}: {j}");
        for f in j["grip_force_n"].as_array().unwrap() {
            assert!(f.as_f64().unwrap() > 2.0, "{name}: {j}");
        }
    }
}

#[test]
fn the_papers_half_second_close_lifts_before_the_fingers_arrive() {
    let j = run_json(
        bin()
            .args([
                "simulate",
                "--json",
                "--quiet",
                "--close-time",
                "0.5",
                "--grasp-depth",
                "paper",
            ])
            .arg(scene("three_primitives.toml")),
    );
    // At 1 rad/s the fingers have turned 0.5 rad of the ≥ 0.8 they need when the lift starts,
    // and neither touches the target. (Whether the still-closing fingers then catch it a few
    // millimetres up depends on the contacts: at rapier's soft 30 Hz it is `missed`, at the
    // default 120 Hz they can scoop it, which `held` as the issue defines it counts.)
    for a in j["grip_angle_rad"].as_array().unwrap() {
        assert!(a.as_f64().unwrap() < 0.55, "{j}");
    }
    for f in j["grip_force_n"].as_array().unwrap() {
        assert!(f.as_f64().unwrap() < 0.5, "{j}");
    }
    let soft = run_json(
        bin()
            .args(["simulate", "--json", "--quiet", "--close-time", "0.5"])
            .args([
                "--grasp-depth",
                "paper",
                "--contact-hz",
                "30",
                "--grip-substeps",
                "8",
            ])
            .arg(scene("three_primitives.toml")),
    );
    assert_eq!(soft["outcome"], "missed", "{}", soft["detail"]);
}

#[test]
fn a_written_plan_replays_and_the_pictures_are_written() {
    let dir = temp_dir("simulate-plan");
    let plan = dir.join("plan.json");
    let s = scene("three_primitives.toml");
    crate::common::run_ok(bin().args(["pick", "--quiet", "--out"]).arg(&plan).arg(&s));
    let png = dir.join("sim.png");
    let html = dir.join("sim.html");
    let j = run_json(
        bin()
            .args(["simulate", "--json", "--quiet"])
            .arg(&s)
            .arg(&plan)
            .arg("--viz")
            .arg(&png)
            .arg("--html")
            .arg(&html),
    );
    assert_eq!(j["outcome"], "held", "{}", j["detail"]);
    let img = image::open(&png).unwrap();
    assert!(img.width() > 100 && img.height() > 100);
    let page = std::fs::read_to_string(&html).unwrap();
    // The replay animates the objects as parts with their own colour.
    assert!(page.contains("\"color\""), "no coloured object parts");
}

/// `simulate --trace`: one row per frame; a held pick keeps the target still in the tool frame
/// from the lift start and ends it 5 cm up, and at μ 0.02 the target stays on the table while
/// the tool rises: the trace shows the slip the outcome names.
#[test]
fn the_trace_shows_a_held_target_still_in_the_tool_and_a_slipping_one_drift() {
    let dir = temp_dir("simulate-trace");
    let plan = dir.join("plan.json");
    let s = scene("three_primitives.toml");
    crate::common::run_ok(bin().args(["pick", "--quiet", "--out"]).arg(&plan).arg(&s));
    let rows = |csv: &Path| -> Vec<Vec<f64>> {
        let text = std::fs::read_to_string(csv).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(primgrasp::simcmd::TRACE_HEADER));
        lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    for (friction, held) in [("0.6", true), ("0.02", false)] {
        let csv = dir.join(format!("trace{friction}.csv"));
        let j = run_json(
            bin()
                .args(["simulate", "--json", "--quiet", "--friction", friction])
                .arg(&s)
                .arg(&plan)
                .arg("--trace")
                .arg(&csv),
        );
        assert_eq!(j["outcome"] == "held", held, "{}", j["detail"]);
        let r = rows(&csv);
        let n = primgrasp::simcmd::TRACE_HEADER.split(',').count();
        assert!(r.iter().all(|row| row.len() == n));
        // Every 50 ms to the end of the replay.
        for w in r.windows(2) {
            assert!(
                (w[1][0] - w[0][0] - 0.05).abs() < 1e-6,
                "{} {}",
                w[0][0],
                w[1][0]
            );
        }
        let duration = j["duration_s"].as_f64().unwrap();
        assert!((r[r.len() - 1][0] - duration).abs() <= 0.05 + 1e-9);
        let lift = j["lift_start_s"].as_f64().unwrap();
        let at_lift = r.iter().find(|row| row[0] >= lift).unwrap();
        let last = &r[r.len() - 1];
        let drift = ((last[17] - at_lift[17]).powi(2)
            + (last[18] - at_lift[18]).powi(2)
            + (last[19] - at_lift[19]).powi(2))
        .sqrt();
        let risen = last[12] - r[0][12];
        // The report's slip is this drift.
        let slip = j["slip_m"].as_f64().unwrap();
        assert!((drift - slip).abs() < 0.005, "drift {drift} vs slip {slip}");
        if held {
            assert!(drift < 0.02 && risen > 0.05, "drift {drift}, risen {risen}");
        } else {
            assert!(drift > 0.05 && risen < 0.02, "drift {drift}, risen {risen}");
        }
    }
}

#[test]
fn bad_input_gets_one_sentence_and_no_file() {
    let dir = temp_dir("simulate-bad");
    let png = dir.join("never.png");
    let s = scene("three_primitives.toml");
    let s = s.to_str().unwrap();
    fails_with(&["simulate", s, "--friction", "0"], "friction = 0");
    fails_with(&["simulate", s, "--mass-scale", "-1"], "mass_scale = -1");
    // A pick scene whose cloud is a recorded file has no ground truth.
    let cloud_scene = dir.join("cloud.toml");
    std::fs::write(
        &cloud_scene,
        "[cloud]\npath = \"scan.pcd\"\ncamera_pose = [0, 0, 1, 0, 0, 0, 1]\n",
    )
    .unwrap();
    std::fs::write(dir.join("scan.pcd"), "not a pcd").unwrap();
    let out = bin().arg("simulate").arg(&cloud_scene).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("recorded cloud") || err.contains("scan.pcd"),
        "{err}"
    );
    // A plan with another robot's joints.
    let plan = dir.join("other.json");
    std::fs::write(&plan, r#"{"joint_names": ["a", "b"], "points": []}"#).unwrap();
    fails_with(
        &["simulate", s, plan.to_str().unwrap()],
        "are not the robot's",
    );
    // A plan for another scene: its grasp is nowhere near this scene's objects.
    let real = dir.join("real.json");
    crate::common::run_ok(
        bin().args(["pick", "--quiet", "--out"]).arg(&real).arg(
            scene("out_of_reach.toml")
                .parent()
                .unwrap()
                .join("reach_limit.toml"),
        ),
    );
    fails_with(
        &[
            "simulate",
            s,
            real.to_str().unwrap(),
            "--viz",
            png.to_str().unwrap(),
        ],
        "the plan is for another scene",
    );
    assert!(!png.exists(), "no picture of a failed simulation");
    // A non-positive mass in the scene file is named.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[[objects]]\nkind = \"sphere\"\nposition = [0.45, 0]\nradius = 0.03\nmass = -0.2\n",
    )
    .unwrap();
    fails_with(
        &["simulate", bad.to_str().unwrap()],
        "objects[0].mass: -0.2 is not a mass in kg",
    );
}

/// `--only` picks entries out of the full run: every entry's placement and noise are drawn all
/// the same, so a view reproduces the full run's (it had drawn afresh for the subset, and a miss
/// seen in the full table could not be looked at alone).
#[test]
fn eval_grasps_only_gives_the_full_runs_views() {
    let run = |only: &str| {
        run_json(
            bin()
                .args([
                    "eval", "grasps", "--only", only, "--runs", "1", "--seed", "3",
                ])
                .args(["--no-ground-truth", "--json", "--quiet"]),
        )
    };
    // Both apples, then the red one alone: it is the second entry of the first run.
    let both = run("Apple");
    let red = run("Apple (red)");
    let both = both.as_array().unwrap();
    let red = red.as_array().unwrap();
    assert_eq!((both.len(), red.len()), (2, 1), "{both:?} {red:?}");
    assert_eq!(both[1]["name"], "Apple (red)");
    for field in [
        "entry",
        "outcome",
        "detail",
        "lift_height_m",
        "mu_required",
        "label",
    ] {
        assert_eq!(
            red[0][field], both[1][field],
            "{field}: {} against {}",
            red[0], both[1]
        );
    }
}

#[test]
fn eval_grasps_saves_each_miss_as_a_scene_and_plan_that_replay_to_the_same_outcome() {
    let dir = temp_dir("eval-misses");
    // At μ = 0.02 with ten times the mass no grasp of the tennis ball can hold.
    let args = ["--friction", "0.02", "--mass-scale", "10"];
    let views = run_json(
        bin()
            .args(["eval", "grasps", "--only", "Tennis ball", "--runs", "1"])
            .args(["--no-ground-truth", "--json", "--quiet", "--save-misses"])
            .arg(&dir)
            .args(args),
    );
    let v = &views[0];
    assert_eq!(v["outcome"], "slipped", "{v}");
    let stem = dir.join("tennis_ball-yaw0-detected");
    let (scene, plan) = (
        stem.with_extension("toml"),
        stem.with_extension("plan.json"),
    );
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().into_string().unwrap())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "tennis_ball-yaw0-detected.plan.json",
            "tennis_ball-yaw0-detected.toml"
        ]
    );
    let text = std::fs::read_to_string(&scene).unwrap();
    assert!(
        text.starts_with("# eval grasps: Tennis ball (yaw 0°"),
        "{text}"
    );
    let rep = run_json(
        bin()
            .arg("simulate")
            .arg(&scene)
            .arg(&plan)
            .arg("--json")
            .args(args),
    );
    assert_eq!(rep["outcome"], v["outcome"], "{rep}");
    assert_eq!(rep["detail"], v["detail"], "{rep}");
    // At the default μ and masses the same plan holds the ball.
    let rep = run_json(bin().arg("simulate").arg(&scene).arg(&plan).arg("--json"));
    assert_eq!(rep["outcome"], "held", "{rep}");
    // The header's synth line renders the cloud the view was detected on: detected again, the
    // planned grasp is there, with the friction the view's grasp needed (to rounding: the PCD
    // stores the points as f32 and the pose goes through text).
    let line = text
        .lines()
        .find(|l| l.starts_with("# the cloud it was planned on: primgrasp synth "))
        .unwrap_or_else(|| panic!("no synth line: {text}"));
    let seed = line
        .split_whitespace()
        .skip_while(|w| *w != "--seed")
        .nth(1)
        .unwrap();
    let (pcd, truth) = crate::common::synth(&dir, &[scene.to_str().unwrap(), "--seed", seed]);
    let det = run_json(bin().arg("detect").arg(&pcd).args([
        "--camera-pose",
        &crate::common::pose_arg(&truth),
        "--json",
    ]));
    let planned: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&plan).unwrap()).unwrap();
    let want = planned["grasp"]["mu_required"].as_f64().unwrap();
    assert_eq!(Some(want), v["mu_required"].as_f64(), "{v}");
    let found = det["objects"][0]["grasps"]
        .as_array()
        .unwrap()
        .iter()
        .any(|g| {
            g["label"] == planned["grasp"]["label"]
                && g["mu_required"]
                    .as_f64()
                    .is_some_and(|m| (m - want).abs() < 1e-9)
        });
    assert!(found, "seed {seed}: no grasp needing {want} in {det}");
}

#[test]
fn eval_soak_simulates_each_plan_and_saves_misses_that_replay_and_replan_to_the_same_outcome() {
    let dir = temp_dir("soak-misses");
    // At μ = 0.02 no grasp holds its object up: every planned scene is a miss.
    let friction = ["--friction", "0.02"];
    let scenes = run_json(
        bin()
            .args(["eval", "soak", "--scenes", "3", "--seed", "1", "--simulate"])
            .args(["--json", "--quiet", "--save-misses"])
            .arg(&dir)
            .args(friction),
    );
    let scenes = scenes.as_array().unwrap();
    let planned: Vec<_> = scenes.iter().filter(|s| s["outcome"] == "valid").collect();
    assert!(!planned.is_empty(), "{scenes:?}");
    for s in &planned {
        let sim = &s["sim"];
        assert_ne!(sim["outcome"], "held", "{s}");
        assert!(sim["target"].as_str().is_some_and(|t| !t.is_empty()), "{s}");
    }
    // Unplanned scenes carry no replay.
    assert!(scenes
        .iter()
        .filter(|s| s["outcome"] != "valid" && s["outcome"] != "invalid")
        .all(|s| s.get("sim").is_none()));
    let s = planned[0];
    let seed = s["seed"].as_u64().unwrap();
    assert_eq!(seed, 1 + s["index"].as_u64().unwrap());
    let scene = dir.join(format!("soak-{seed}.toml"));
    let plan = dir.join(format!("soak-{seed}.plan.json"));
    let text = std::fs::read_to_string(&scene).unwrap();
    assert!(
        text.starts_with(&format!("# eval soak, scene seed {seed} (")),
        "{text}"
    );
    // The saved plan replays to the soak's outcome, and the pick scene file plans it again
    // (the soak's start, scan noise and planner seed) to the same one.
    for args in [
        vec![scene.as_os_str(), plan.as_os_str()],
        vec![scene.as_os_str()],
    ] {
        let rep = run_json(
            bin()
                .arg("simulate")
                .args(&args)
                .arg("--json")
                .args(friction),
        );
        assert_eq!(rep["outcome"], s["sim"]["outcome"], "{args:?}: {rep}");
        assert_eq!(rep["detail"], s["sim"]["detail"], "{args:?}: {rep}");
        assert_eq!(rep["lift_height_m"], s["sim"]["lift_height_m"], "{rep}");
    }
    // The soak's μ is the plan's, where the plan executes its grasp; at the nominal pose it is
    // the grasp's own score.
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let executed = file["stats"]["executed_mu_required"].as_f64();
    assert_eq!(executed, s["sim"]["mu_required"].as_f64(), "{s}");
    let pose = |v: &serde_json::Value| -> Vec<f64> {
        v["pose"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect()
    };
    let (a, b) = (pose(&file["executed_grasp"]), pose(&file["grasp"]));
    if a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6) {
        let nominal = file["grasp"]["mu_required"].as_f64();
        let close = match (executed, nominal) {
            (Some(e), Some(n)) => (e - n).abs() < 1e-3,
            (e, n) => e == n,
        };
        assert!(close, "{executed:?} vs {nominal:?}");
    }
}

/// A soak table with no plan is saved too, with --save-misses: its ground truth and a pick
/// scene file (no plan), and `pick` on that file fails with the soak's reason. (Of the first 8
/// tables, seed 6 or 8 is not planned, with or without the YCB meshes in the catalogue.)
#[test]
fn eval_soak_saves_an_unplanned_table_that_pick_plans_again_to_the_same_reason() {
    let dir = temp_dir("soak-unplanned");
    let scenes = run_json(
        bin()
            .args(["eval", "soak", "--scenes", "8", "--seed", "1", "--simulate"])
            .args(["--json", "--quiet", "--save-misses"])
            .arg(&dir),
    );
    let s = scenes
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["outcome"] == "not_planned")
        .unwrap_or_else(|| panic!("no unplanned table: {scenes}"));
    let seed = s["seed"].as_u64().unwrap();
    let scene = dir.join(format!("soak-{seed}.toml"));
    assert!(dir.join(format!("soak-{seed}.scene.toml")).is_file());
    assert!(!dir.join(format!("soak-{seed}.plan.json")).exists());
    let text = std::fs::read_to_string(&scene).unwrap();
    let objects: Vec<&str> = s["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap())
        .collect();
    assert!(
        text.starts_with(&format!(
            "# eval soak, scene seed {seed} ({}): not planned: {}: {}",
            objects.join(", "),
            s["cause"].as_str().unwrap(),
            s["detail"].as_str().unwrap()
        )),
        "{text}\n{s}"
    );
    let err = pick_fails(&scene, &dir);
    // The soak's reason is the last grasp's, which pick lists too.
    let detail = s["detail"].as_str().unwrap();
    assert!(err.contains(detail), "{detail:?} not in {err}");
}

/// A detected view that cannot be planned is saved as its ground truth and a pick scene file
/// that plans it again from the same cloud (the lying 19 × 27 cm Cereals box: every grasp spans
/// 19 cm, wider than the hand opens); its noise seed is above TOML's integers and is written as
/// a string, which `[cloud] seed` takes.
#[test]
fn eval_grasps_saves_an_unplanned_view_that_pick_plans_again_to_the_same_reasons() {
    let dir = temp_dir("eval-unplanned");
    let views = run_json(
        bin()
            .args(["eval", "grasps", "--only", "Cereals box", "--runs", "1"])
            .args(["--no-ground-truth", "--json", "--quiet", "--save-misses"])
            .arg(&dir),
    );
    let views = views.as_array().unwrap();
    let v = views
        .iter()
        .find(|v| v["lying"] == true && v["yaw_deg"] == 0.0)
        .unwrap();
    assert!(v["outcome"].is_null(), "{v}");
    assert_eq!(v["feasible"], 0, "{v}");
    let stem = dir.join("cereals_box-yaw0-lying-detected");
    assert!(stem.with_extension("scene.toml").is_file());
    assert!(!stem.with_extension("plan.json").exists());
    let scene = stem.with_extension("toml");
    let text = std::fs::read_to_string(&scene).unwrap();
    assert!(
        text.starts_with(
            "# eval grasps: Cereals box (yaw 0°, lying), Detected grasps, not planned: nothing could be planned"
        ),
        "{text}"
    );
    assert!(
        text.contains("seed = \""),
        "the seed fits an integer now: {text}"
    );
    // Every planned (held) view is left out.
    let held = views.iter().filter(|v| v["outcome"] == "held").count();
    let files = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(files, 2 * (views.len() - held), "{views:?}");
    let err = pick_fails(&scene, &dir);
    let grasps = v["grasps"].as_u64().unwrap() as usize;
    assert!(
        err.contains(&format!(
            "nothing can be picked ({grasps} grasps of 1 objects tried"
        )),
        "{err}"
    );
    assert_eq!(err.matches(": too_wide: ").count(), grasps, "{err}");
}
