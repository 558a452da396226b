//! Pick planning on every scene of scenes/pick: the expected outcome, valid trajectories that
//! start at the start, reach the grasp's TSR and end lifted; determinism across processes; and
//! success statistics over many runs.
use crate::common::{bin, temp_dir};
use primgrasp::pickcmd::{run_pick, scene_input, PickScene};
use std::path::{Path, PathBuf};

fn pick_scenes() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/pick");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

fn check_plan(input: &primgrasp::pickcmd::PickInput, plan: &primgrasp_plan::Plan, what: &str) {
    let arm = &input.robot.arm;
    assert_eq!(
        plan.points[0], input.start,
        "{what}: starts at the start configuration"
    );
    let at_grasp = arm.fk(&plan.points[plan.grasp_index]);
    assert!(
        plan.tsr.contains(&at_grasp, 1e-4),
        "{what}: the tool is in the grasp's TSR at grasp_index"
    );
    let end = arm.fk(&plan.points[plan.lift_index]);
    let d = end.translation.vector - at_grasp.translation.vector;
    assert!(
        (d.z - input.params.lift).abs() < 1e-3 && d.x.hypot(d.y) < 1e-3,
        "{what}: lifted straight up by {:?}",
        d
    );
    assert!(plan.pregrasp_index < plan.grasp_index && plan.grasp_index < plan.lift_index);
    // The friction the executed grasp needs is scored (it may be infinite: cannot hold), and
    // where the trajectory reaches the nominal pose it is the grasp's own score.
    assert!(
        !plan.executed_mu_required.is_nan(),
        "{what}: no friction score"
    );
    let nominal = &plan.grasp.base_from_tool;
    if (at_grasp.to_homogeneous() - nominal.to_homogeneous())
        .abs()
        .max()
        < 1e-6
    {
        let (e, n) = (plan.executed_mu_required, plan.grasp.mu_required);
        assert!(e == n || (e - n).abs() < 1e-3, "{what}: {e} vs {n}");
    }
}

#[test]
fn every_pick_scene_gives_its_expected_outcome_and_valid_plans() {
    let scenes = pick_scenes();
    assert!(scenes.len() >= 8, "scenes/pick holds at least 8 scenes");
    for p in &scenes {
        let what = p.display().to_string();
        let (input, spec): (_, PickScene) = scene_input(p, None).unwrap();
        let expect = spec
            .expect
            .clone()
            .unwrap_or_else(|| panic!("{what}: no [expect]"));
        let out = run_pick(&input, true).unwrap();
        match (expect.outcome.as_str(), &out.plan) {
            ("picked", Some(plan)) => {
                check_plan(&input, plan, &what);
                if let Some(l) = &expect.label {
                    assert_eq!(plan.grasp.label, l, "{what}");
                }
                if let Some(k) = &expect.primitive {
                    let got = out
                        .objects
                        .iter()
                        .find(|o| o.0 == plan.object_id)
                        .map(|o| o.1.clone());
                    assert_eq!(got.as_deref(), Some(k.as_str()), "{what}");
                }
                // The independent check passes on the written file.
                let dir = temp_dir("pick-validate");
                let file = dir.join("plan.json");
                let json = primgrasp::pickcmd::plan_json(&input.robot, plan, false);
                std::fs::write(&file, serde_json::to_string(&json).unwrap()).unwrap();
                let problems = primgrasp::pickcmd::run_validate(&input, &file).unwrap();
                assert!(problems.is_empty(), "{what}: {problems:?}");
            }
            ("no_pick", None) => {
                assert!(
                    !out.attempts.is_empty(),
                    "{what}: every grasp's reason is reported"
                );
                for a in &out.attempts {
                    assert!(
                        expect
                            .reasons
                            .iter()
                            .any(|r| a.outcome.code() == r.as_str()),
                        "{what}: {} not among {:?}",
                        a.outcome,
                        expect.reasons
                    );
                }
            }
            (e, got) => panic!(
                "{what}: expected {e}, got {}",
                if got.is_some() { "a plan" } else { "no plan" }
            ),
        }
    }
}

#[test]
fn same_scene_and_seed_give_a_byte_identical_plan_in_separate_processes() {
    let dir = temp_dir("pick-determinism");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/pick/tall_obstacle.toml");
    let mut outs = Vec::new();
    for name in ["a.json", "b.json"] {
        let f = dir.join(name);
        let o = bin()
            .arg("pick")
            .arg(&scene)
            .args(["--quiet", "--seed", "3", "--out"])
            .arg(&f)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        outs.push(std::fs::read(&f).unwrap());
    }
    assert!(!outs[0].is_empty());
    assert!(
        outs[0] == outs[1],
        "plan.json differs between two runs of the same seed"
    );
    // And the CLI's validate accepts it.
    let o = bin()
        .arg("validate")
        .arg(&scene)
        .arg(dir.join("a.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&outs[0]).unwrap();
    for k in [
        "joint_names",
        "points",
        "grasp",
        "pregrasp_index",
        "grasp_index",
        "lift_index",
        "gripper",
        "stats",
    ] {
        assert!(!j[k].is_null(), "plan.json has {k}");
    }
    let p0 = &j["points"][0];
    for k in [
        "positions",
        "velocities",
        "accelerations",
        "time_from_start",
    ] {
        assert!(!p0[k].is_null(), "points have {k}");
    }
    assert_eq!(j["gripper"][1]["command"], "close");
}

/// `primgrasp pick scenes/pick/NAME --out DIR/plan.json` in a fresh folder: its output and the
/// plan's path.
fn pick_to_file(name: &str, tag: &str) -> (std::process::Output, PathBuf) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes/pick")
        .join(name);
    let f = temp_dir(tag).join("plan.json");
    let o = bin()
        .arg("pick")
        .arg(&scene)
        .arg("--out")
        .arg(&f)
        .output()
        .unwrap();
    (o, f)
}

#[test]
fn nothing_to_pick_exits_non_zero_with_every_reason() {
    let (o, f) = pick_to_file("out_of_reach.toml", "pick-fail");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("out_of_reach") && err.contains("nothing can be picked"),
        "{err}"
    );
    assert!(!f.exists(), "no plan file on failure");
}

#[test]
fn a_tampered_plan_fails_validation() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/pick/tall_obstacle.toml");
    let (input, _) = scene_input(&p, None).unwrap();
    let out = run_pick(&input, true).unwrap();
    let plan = out.plan.expect("picked");
    let mut json =
        serde_json::to_value(primgrasp::pickcmd::plan_json(&input.robot, &plan, false)).unwrap();
    // Teleport one mid-transit point: a velocity jump, and a collision with the table.
    let k = plan.pregrasp_index / 2;
    json["points"][k]["positions"] = serde_json::json!([0.0, 1.2, 1.0, 0.0, 0.0, 0.0]);
    let dir = temp_dir("pick-tamper");
    let f = dir.join("plan.json");
    std::fs::write(&f, serde_json::to_string(&json).unwrap()).unwrap();
    let problems = primgrasp::pickcmd::run_validate(&input, &f).unwrap();
    assert!(problems.iter().any(|p| p.contains("rad/s")), "{problems:?}");
}

#[test]
fn the_plan_file_reads_back_as_the_type_pick_writes_and_older_files_still_read() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/pick/three_primitives.toml");
    let (input, _) = scene_input(&p, None).unwrap();
    let plan = run_pick(&input, true).unwrap().plan.expect("picked");
    let written = primgrasp::pickcmd::plan_json(&input.robot, &plan, true);
    let text = serde_json::to_string_pretty(&written).unwrap();
    let f = primgrasp::pickcmd::parse_plan(&text, Path::new("plan.json"), &input.robot).unwrap();
    // One type both ways: every field back as written, and the trajectory as planned.
    assert_eq!(f.json, written);
    assert_eq!(f.points, plan.points);
    assert_eq!(
        (f.pregrasp_index, f.grasp_index, f.object_id),
        (plan.pregrasp_index, plan.grasp_index, plan.object_id)
    );
    assert_eq!(f.json.grasp.label, plan.grasp.label);
    assert_eq!(f.json.gripper[1].command, "close");
    // A file from before `executed_grasp` and `velocity_limits` existed still reads.
    let mut old = serde_json::to_value(&written).unwrap();
    let o = old.as_object_mut().unwrap();
    o.remove("executed_grasp");
    o.remove("velocity_limits");
    let f = primgrasp::pickcmd::parse_plan(&old.to_string(), Path::new("old.json"), &input.robot)
        .unwrap();
    assert!(f.json.velocity_limits.is_empty());
    assert_eq!(f.points, plan.points);
    // A field of the wrong type is named.
    let mut bad = serde_json::to_value(&written).unwrap();
    bad["gripper"][1]["command"] = serde_json::json!(7);
    let err = primgrasp::pickcmd::parse_plan(&bad.to_string(), Path::new("bad.json"), &input.robot)
        .err()
        .expect("a number is not a gripper command")
        .to_string();
    assert!(
        err.contains("bad.json: not a plan file") && err.contains("invalid type"),
        "{err}"
    );
}

#[test]
fn success_statistics_over_many_runs() {
    // OMPL's own test style: repeated runs in one process (OMPL's generator, seeded once per
    // process, gives every run its own samples). Every returned plan must validate.
    // PRIMGRASP_LONG=1: 50 runs on every feasible scene; otherwise 10 runs on three of them.
    let long = std::env::var_os("PRIMGRASP_LONG").is_some();
    let runs: usize = if long { 50 } else { 10 };
    let names: Vec<String> = if long {
        pick_scenes()
            .into_iter()
            .filter(|p| {
                PickScene::read(p)
                    .unwrap()
                    .expect
                    .is_some_and(|e| e.outcome == "picked")
            })
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    } else {
        [
            "tall_obstacle.toml",
            "three_primitives.toml",
            "one_grasp_free.toml",
        ]
        .map(String::from)
        .to_vec()
    };
    for name in &names {
        let name = name.as_str();
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../scenes/pick")
            .join(name);
        let mut ok = 0;
        for seed in 0..runs as u64 {
            let (input, _) = scene_input(&p, Some(seed)).unwrap();
            let out = run_pick(&input, true).unwrap();
            if let Some(plan) = &out.plan {
                check_plan(&input, plan, name);
                let dir = temp_dir("pick-stats");
                let f = dir.join("plan.json");
                let json = primgrasp::pickcmd::plan_json(&input.robot, plan, false);
                std::fs::write(&f, serde_json::to_string(&json).unwrap()).unwrap();
                assert!(
                    primgrasp::pickcmd::run_validate(&input, &f)
                        .unwrap()
                        .is_empty(),
                    "{name} seed {seed}"
                );
                ok += 1;
            }
        }
        eprintln!("{name}: {ok} of {runs} planned, every plan valid");
        assert!(
            ok as f64 >= 0.98 * runs as f64,
            "{name}: {ok} of {runs} planned"
        );
    }
}

#[test]
fn base_pose_moves_the_world_into_the_robot_frame() {
    // The same synthetic table with the robot base 5 cm to the left in the world: objects
    // appear 5 cm to the right (−y) in the base frame, and the pick still plans and validates.
    let dir = temp_dir("pick-base-pose");
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let text = format!(
        "[robot]\nconfig = {:?}\nstart = \"Home\"\nbase_pose = [0.0, 0.05, 0.0, 0.0, 0.0, 0.0, 1.0]\n[cloud]\nsynth = {:?}\n",
        scenes.join("../robots/mico").display().to_string(),
        scenes.join("tall_obstacle.toml").display().to_string()
    );
    let f = dir.join("moved.toml");
    std::fs::write(&f, text).unwrap();
    let (moved, _) = scene_input(&f, None).unwrap();
    let (plain, _) = scene_input(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/pick/tall_obstacle.toml"),
        None,
    )
    .unwrap();
    let d = moved.camera.translation.vector - plain.camera.translation.vector;
    assert!(
        (d - nalgebra::Vector3::new(0.0, -0.05, 0.0)).norm() < 1e-12,
        "{d:?}"
    );
    let out = run_pick(&moved, true).unwrap();
    let plan = out.plan.expect("picked");
    check_plan(&moved, &plan, "moved base");
}

/// The MICO's Home as the robot reports it (continuous joints 1 and 4 past π), and the same
/// configuration wrapped into [−π, π].
const HOME_REPORTED: &str = "4.80469,2.92482,1.002,4.20319,1.4458,1.3233";

#[test]
fn a_start_past_pi_is_kept_exactly_and_continuous_joints_take_the_short_way() {
    let robot = primgrasp_robot::Robot::builtin_mico().unwrap();
    let tau = std::f64::consts::TAU;
    let reported: Vec<f64> = HOME_REPORTED
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let wrapped: Vec<f64> = reported
        .iter()
        .zip(&robot.arm.continuous)
        .map(|(&v, &c)| {
            if c {
                (v + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
            } else {
                v
            }
        })
        .collect();
    let dir = temp_dir("pick-continuous");
    for scene in ["sphere", "mug_and_can", "three_primitives"] {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenes/pick/{scene}.toml"));
        for (name, start) in [("reported", &reported), ("wrapped", &wrapped)] {
            let arg = start
                .iter()
                .map(|v| format!("{v}"))
                .collect::<Vec<_>>()
                .join(",");
            let f = dir.join(format!("{scene}-{name}.json"));
            let o = bin()
                .arg("pick")
                .arg(&path)
                .args(["--quiet", "--start", &arg, "--out"])
                .arg(&f)
                .output()
                .unwrap();
            assert!(
                o.status.success(),
                "{scene} {name}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
            let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
            let pts: Vec<(f64, Vec<f64>)> = j["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| {
                    (
                        p["time_from_start"].as_f64().unwrap(),
                        p["positions"]
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|v| v.as_f64().unwrap())
                            .collect(),
                    )
                })
                .collect();
            // The first point is the start, bit for bit, in the robot's own values.
            assert_eq!(&pts[0].1, start, "{scene} {name}: first point");
            // No jump: every step within the velocity limit over the sample period.
            for w in pts.windows(2) {
                let dt = w[1].0 - w[0].0;
                for (k, (a, b)) in w[0].1.iter().zip(&w[1].1).enumerate() {
                    assert!(
                        (b - a).abs() <= robot.velocity_limits[k] * dt * 1.001 + 1e-9,
                        "{scene} {name}: joint {} steps {:.4} rad in {dt} s at {} s",
                        k + 1,
                        b - a,
                        w[0].0
                    );
                }
            }
            // Joint 1 turns the short way round: less than half a turn from start to lift.
            let last = &pts[pts.len() - 1].1;
            assert!(
                (last[0] - start[0]).abs() <= std::f64::consts::PI,
                "{scene} {name}: joint 1 {} → {}",
                start[0],
                last[0]
            );
            // And validate accepts it.
            let o = bin().arg("validate").arg(&path).arg(&f).output().unwrap();
            assert!(
                o.status.success(),
                "{scene} {name}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
}

#[test]
fn velocity_scale_times_the_plan_to_the_scaled_limits_and_the_executed_grasp_is_written() {
    let robot = primgrasp_robot::Robot::builtin_mico().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/pick/sphere.toml");
    let dir = temp_dir("pick-velocity-scale");
    let f = dir.join("plan.json");
    // 0.417 of the URDF's limits keeps all six joints at or under MoveIt's 0.35 rad/s.
    let o = bin()
        .arg("pick")
        .arg(&scene)
        .args(["--quiet", "--velocity-scale", "0.417", "--out"])
        .arg(&f)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
    let limits: Vec<f64> = j["velocity_limits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (k, l) in limits.iter().enumerate() {
        assert!(
            (l - robot.velocity_limits[k] * 0.417).abs() < 1e-12,
            "joint {k}: {l}"
        );
        assert!(*l <= 0.35 + 1e-9, "joint {k}: {l}");
    }
    let pts = j["points"].as_array().unwrap();
    let q = |p: &serde_json::Value| -> Vec<f64> {
        p["positions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let dt = j["stats"]["sample_period_s"].as_f64().unwrap();
    for w in pts.windows(2) {
        let (a, b) = (q(&w[0]), q(&w[1]));
        for k in 0..6 {
            assert!(
                (b[k] - a[k]).abs() / dt <= limits[k] * 1.001,
                "joint {} at {} rad/s",
                k + 1,
                (b[k] - a[k]).abs() / dt
            );
        }
    }
    // At rest at both ends.
    for p in [&pts[0], &pts[pts.len() - 1]] {
        for key in ["velocities", "accelerations"] {
            assert!(p[key]
                .as_array()
                .unwrap()
                .iter()
                .all(|v| v.as_f64() == Some(0.0)));
        }
    }
    // The executed grasp is the FK of the grasp_index point.
    let gi = j["grasp_index"].as_u64().unwrap() as usize;
    let tool = robot.arm.fk(&q(&pts[gi]));
    let pos: Vec<f64> = j["executed_grasp"]["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (tool.translation.vector - nalgebra::Vector3::new(pos[0], pos[1], pos[2])).norm() < 1e-6
    );
    // Slower than at full speed.
    let full = dir.join("full.json");
    let o = bin()
        .arg("pick")
        .arg(&scene)
        .args(["--quiet", "--out"])
        .arg(&full)
        .output()
        .unwrap();
    assert!(o.status.success());
    let jf: serde_json::Value = serde_json::from_slice(&std::fs::read(&full).unwrap()).unwrap();
    assert!(
        j["stats"]["duration_s"].as_f64().unwrap() > jf["stats"]["duration_s"].as_f64().unwrap()
    );
    // Out of range: named, non-zero exit, no file.
    for bad in ["0", "1.5", "-0.2", "nan"] {
        let g = dir.join(format!("bad{bad}.json"));
        let o = bin()
            .arg("pick")
            .arg(&scene)
            .args(["--quiet", "--velocity-scale", bad, "--out"])
            .arg(&g)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{bad}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--velocity-scale"), "{bad}: {err}");
        assert!(!g.exists(), "{bad}: a file was written");
    }
}

#[test]
fn attempt_outcomes_are_typed_the_picked_grasp_last_and_a_bad_start_fails_every_grasp_at_start() {
    use primgrasp_plan::{AttemptOutcome, PlanStage};
    let scene = pick_scenes()
        .into_iter()
        .find(|p| p.ends_with("three_primitives.toml"))
        .expect("scenes/pick/three_primitives.toml");
    let (mut input, _) = scene_input(&scene, None).unwrap();
    let out = run_pick(&input, true).unwrap();
    let plan = out.plan.expect("three_primitives is picked");
    let last = out.attempts.last().unwrap();
    assert_eq!(last.outcome, AttemptOutcome::Planned);
    assert_eq!(last.outcome.to_string(), "planned");
    assert_eq!(
        (last.object_id, last.grasp_index),
        (plan.object_id, plan.grasp_index_in_object)
    );
    assert_eq!(
        out.attempts
            .iter()
            .filter(|a| a.outcome.is_planned())
            .count(),
        1
    );
    for a in &out.attempts[..out.attempts.len() - 1] {
        if let AttemptOutcome::Rejected { reason, detail } = &a.outcome {
            assert_eq!(
                a.outcome.to_string(),
                format!("{}: {detail}", reason.code())
            );
        }
    }
    // Joint 2 past its upper limit: no grasp can be planned, each fails at the start.
    let j = 1;
    input.start[j] = input.robot.arm.upper[j] + 0.1;
    let out = run_pick(&input, true).unwrap();
    assert!(out.plan.is_none());
    let failed: Vec<_> = out
        .attempts
        .iter()
        .filter(|a| !matches!(a.outcome, AttemptOutcome::Rejected { .. }))
        .collect();
    assert!(
        !failed.is_empty(),
        "some grasp is feasible and reaches planning"
    );
    for a in failed {
        assert!(
            matches!(&a.outcome, AttemptOutcome::Failed { stage: PlanStage::Start, detail }
                if detail.starts_with("start configuration")),
            "{:?}",
            a.outcome
        );
        assert_eq!(a.outcome.code(), "start");
    }
}

#[test]
fn detecting_and_planning_in_four_threads_gives_the_serial_results() {
    // The scene, robot and planner inputs are Send + Sync, and every random step is seeded
    // from the input: four picks at once equal the same four one after another.
    fn is_send_sync<T: Send + Sync>() {}
    is_send_sync::<primgrasp::pickcmd::PickInput>();
    is_send_sync::<primgrasp_robot::Robot>();
    is_send_sync::<primgrasp_plan::Plan>();
    let names = [
        "three_primitives.toml",
        "tall_obstacle.toml",
        "mug_and_can.toml",
        "four_objects.toml",
    ];
    let inputs: Vec<_> = names
        .iter()
        .map(|n| {
            let p = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../scenes/pick")
                .join(n);
            scene_input(&p, Some(3)).unwrap().0
        })
        .collect();
    let pick = |input: &primgrasp::pickcmd::PickInput| {
        let out = run_pick(input, true).unwrap();
        let plan = out.plan.expect("picked");
        (
            out.objects,
            plan.object_id,
            plan.grasp_index_in_object,
            plan.points,
        )
    };
    let serial: Vec<_> = inputs.iter().map(pick).collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = inputs.iter().map(|i| s.spawn(move || pick(i))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for ((a, b), n) in serial.iter().zip(&parallel).zip(names) {
        assert_eq!(
            a, b,
            "{n}: four threads at once changed the detection or the plan"
        );
    }
}

#[test]
fn pick_prints_the_friction_the_executed_grasp_needs() {
    let (o, f) = pick_to_file("sphere.toml", "pick-friction-note");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out
        .lines()
        .find(|l| l.starts_with("friction: "))
        .unwrap_or_else(|| panic!("no friction line in {out}"));
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
    let mu = j["stats"]["executed_mu_required"]
        .as_f64()
        .expect("a finite score");
    assert!(line.contains(&format!("needs μ {mu:.2}")), "{line} vs {mu}");
    let design = primgrasp_plan::PickParams::default().design_friction;
    let within = line.contains(&format!("within the design μ {design}"));
    assert_eq!(within, mu <= design, "{line}");
}
