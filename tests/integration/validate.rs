//! The independent validator (`primgrasp validate`, `primgrasp::validate`): it catches what the
//! planner's checker misses between samples, and its continuous-time bound is sound.

use nalgebra::{Isometry3, Point3};
use parry3d_f64::shape::SharedShape;
use primgrasp::pickcmd::{run_pick, scene_input};
use primgrasp::validate::Validator;
use primgrasp_world::convert::pose_to_parry;
use primgrasp_world::{Obstacle, ObstacleKind, World};
use std::path::Path;

fn planned(name: &str) -> (primgrasp::pickcmd::PickInput, primgrasp_plan::Plan) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes/pick")
        .join(name);
    let (input, _) = scene_input(&p, None).unwrap();
    let plan = run_pick(&input, true).unwrap().plan.expect("picked");
    (input, plan)
}

/// Every `k`-th sample (the last kept), at `k` times the period: the same velocities, and
/// k times the motion between samples.
fn decimate(points: &[Vec<f64>], k: usize) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = points.iter().step_by(k).cloned().collect();
    if (points.len() - 1) % k != 0 {
        out.push(points[points.len() - 1].clone());
    }
    out
}

#[test]
fn the_validator_catches_an_obstacle_between_samples_that_the_planners_checker_misses() {
    let (input, plan) = planned("three_primitives.toml");
    let robot = &input.robot;
    let hand = robot
        .tree
        .index("m1n6s200_link_6")
        .expect("the MICO's hand link");
    let mut poses = Vec::new();
    let v = Validator::new(robot).unwrap();
    // The transit kept every k-th sample, k growing until some segment sweeps the hand far
    // enough: a 1 cm ball inside the hand's hull halfway along it, and more than 3 cm from the
    // hand at both of its samples.
    let mut found = None;
    for k in [40, 80, 120, 200, 300] {
        let coarse = decimate(&plan.points[..=plan.pregrasp_index], k);
        for s in 0..coarse.len() - 1 {
            let mid: Vec<f64> = coarse[s]
                .iter()
                .zip(&coarse[s + 1])
                .map(|(a, b)| (a + b) / 2.0)
                .collect();
            robot.tree.link_poses(&mid, &mut poses);
            let ball = poses[hand] * Point3::new(0.0, 0.0, -0.06);
            let mut world = World::default();
            world.obstacles.push(Obstacle::new(
                ObstacleKind::Object(7),
                SharedShape::ball(0.01),
                pose_to_parry(&Isometry3::translation(ball.x, ball.y, ball.z)),
            ));
            let ends = [&coarse[s], &coarse[s + 1]].map(|q| {
                v.check(&world, 0, &[q.clone(), q.clone()], 1.0, 1, 1, 0.0)
                    .unwrap()
                    .min_clearance
                    .map_or(0.0, |c| c.distance_m)
            });
            if ends.iter().all(|d| *d > 0.03) {
                found = Some((s, world, coarse.clone(), plan.dt * k as f64));
                break;
            }
        }
        if found.is_some() {
            break;
        }
    }
    let (s, world, coarse, dt) =
        found.expect("a transit segment that sweeps the hand more than 6 cm");
    let n = coarse.len();
    // The planner's own check, made to look only at the samples (a 10 rad resolution): clean.
    let fparams = primgrasp_plan::FeasibilityParams::default();
    let checker = primgrasp_plan::Checker::new(robot, world.clone(), input.gripper, fparams);
    let planner = primgrasp_plan::validate(&checker, 0, &coarse, dt, n - 1, n - 1, 10.0, 10.0);
    assert!(
        !planner.iter().any(|p| p.contains("object 7")),
        "the sample-only check should miss the ball: {planner:?}"
    );
    // The independent one bounds the motion between the samples and finds it.
    let r = v
        .check(&world, 0, &coarse, dt, n - 1, n - 1, 0.005)
        .unwrap();
    let hit = format!("points[{s}..{}]", s + 1);
    assert!(
        r.problems
            .iter()
            .any(|p| p.starts_with(&hit) && p.contains("object 7")),
        "{hit} should come within the margin of object 7: {:?}",
        r.problems
    );
    assert!(r.guaranteed_clearance_m.unwrap() < 0.005);
}

#[test]
fn the_continuous_time_bound_never_exceeds_the_clearance_anywhere_along_the_motion() {
    for name in ["three_primitives.toml", "tall_obstacle.toml"] {
        let (input, plan) = planned(name);
        let robot = &input.robot;
        let world = primgrasp::pickcmd::perceived_world(&input).unwrap();
        let v = Validator::new(robot).unwrap();
        let k = 25;
        let coarse = decimate(&plan.points[..=plan.pregrasp_index], k);
        let n = coarse.len();
        let r = v
            .check(
                &world,
                plan.object_id,
                &coarse,
                plan.dt * k as f64,
                n - 1,
                n - 1,
                0.0,
            )
            .unwrap();
        let bound = r.guaranteed_clearance_m.unwrap();
        let sampled = r.min_clearance.as_ref().unwrap().distance_m;
        assert!(bound <= sampled + 1e-12, "{name}: {bound} > {sampled}");
        // The same straight-line motion sampled 50 times finer: no point comes nearer than the
        // bound promised.
        let mut dense = Vec::new();
        for w in coarse.windows(2) {
            for j in 0..50 {
                let s = j as f64 / 50.0;
                dense.push(
                    w[0].iter()
                        .zip(&w[1])
                        .map(|(a, b)| a + (b - a) * s)
                        .collect(),
                );
            }
        }
        dense.push(coarse[n - 1].clone());
        let m = dense.len();
        let d = v
            .check(&world, plan.object_id, &dense, plan.dt, m - 1, m - 1, 0.0)
            .unwrap();
        let finest = d.min_clearance.unwrap().distance_m;
        assert!(
            finest >= bound - 1e-9,
            "{name}: the motion comes to {finest} m, under the bound {bound} m"
        );
        assert!(
            bound > 0.0,
            "{name}: a collision-free plan keeps a positive bound"
        );
    }
}

#[test]
fn validate_prints_the_least_clearance_and_where_and_rejects_a_bad_margin() {
    let (input, plan) = planned("three_primitives.toml");
    let dir = crate::common::temp_dir("validate-indep");
    let f = dir.join("plan.json");
    std::fs::write(
        &f,
        serde_json::to_string(&primgrasp::pickcmd::plan_json(&input.robot, &plan, false)).unwrap(),
    )
    .unwrap();
    let scene =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/pick/three_primitives.toml");
    let out = crate::common::run_ok(
        crate::common::bin()
            .arg("validate")
            .arg(&scene)
            .arg(&f)
            .arg("--json"),
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["problems"].as_array().unwrap().len(), 0);
    assert_eq!(j["margin_m"], 0.005);
    let c = &j["min_clearance"];
    assert!(c["distance_m"].as_f64().unwrap() >= 0.005, "{c}");
    assert!(
        c["link"].as_str().unwrap().starts_with("m1n6s200_link"),
        "{c}"
    );
    assert!(j["guaranteed_clearance_m"].as_f64().unwrap() <= c["distance_m"].as_f64().unwrap());
    let bad = crate::common::bin()
        .arg("validate")
        .arg(&scene)
        .arg(&f)
        .args(["--margin", "-1"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("--margin -1: need a safety margin in metres"),
        "{err}"
    );
}

#[test]
fn fifty_random_pick_scenes_give_no_invalid_plan() {
    // The CI size of `./x soak` (1000): random objects, poses, table heights and start states,
    // a third of them with the continuous joints a whole turn past Home; every plan through the
    // independent validator at its 5 mm margin, planned with the planner's 5 mm clearance.
    let robot = primgrasp_robot::Robot::builtin_mico().unwrap();
    let meshes = Path::new("../../../shared/data/meshes");
    let scenes = primgrasp::soak::run(
        &robot,
        &primgrasp::soak::SoakParams::default(),
        meshes,
        || {},
    )
    .unwrap();
    assert_eq!(scenes.len(), 50);
    let invalid: Vec<_> = scenes
        .iter()
        .filter(|s| matches!(s.outcome, primgrasp::soak::SoakOutcome::Invalid { .. }))
        .collect();
    assert!(invalid.is_empty(), "{invalid:?}");
    let planned = scenes
        .iter()
        .filter(|s| matches!(s.outcome, primgrasp::soak::SoakOutcome::Valid { .. }))
        .count();
    // Not a figure to meet, a sign the soak plans at all: most scenes hold a graspable object.
    assert!(planned >= 35, "{planned} of 50 planned");
    assert!(scenes.iter().any(|s| s.turned) && scenes.iter().any(|s| !s.turned));
    // Starts as the robot reports them: within 0.6 rad of Home, or a whole turn past it on
    // every continuous joint.
    let home = robot.named("Home").unwrap();
    for s in &scenes {
        for (j, (q, h)) in s.start.iter().zip(&home).enumerate() {
            let d = (q - h).abs();
            if robot.arm.continuous[j] && s.turned {
                assert!((d - std::f64::consts::TAU).abs() <= 0.6, "{j}: {q} vs {h}");
            } else {
                assert!(d <= 0.6, "{j}: {q} vs {h}");
            }
        }
    }
}

#[test]
fn the_planners_clearance_keeps_plans_the_contact_only_check_lets_too_close() {
    // Three scenes of the 1000-scene soak (seeds 268, 320, 906) that the planner, checking
    // its URDF primitives for contact only, plans within the validator's 5 mm of an object or
    // the table: in transit with a fingertip 4.4 and 4.3 mm over the table, and on the approach
    // with a fingertip 3.0 mm from a box. With its 5 mm clearance
    // every one plans and passes the independent validator. These pins follow the grasps and
    // the scans: on 2026-12-22 the side grasps' new height took seeds 90, 183 and 682 out of
    // the set, and the box side grasps' TSR (no slide above the face) took 556; later that day
    // the soak's noise seeds were kept within TOML's integers (so that a saved miss's scene
    // file carries its seed), which redrew the scans of about half the scenes and took 628 and
    // 917 out (9 and 641 are two of the 14 offenders of that run). On 2026-12-23 weighing the
    // TSR's poses by the friction they need (feasibility's `robust_poses`) changed seed 641's
    // grasp pose, whose contact-only plan then kept 37 mm; 68 took its place (one of the 11
    // offenders of that run: a fingertip 4.8 mm from a neighbouring object on the approach).
    // On 2026-12-24 the soak stopped drawing objects whose footprints overlap (a lying can 14 cm
    // from a ball reached into it), which redrew 68's and 421's scenes; 352 and 906, two of the
    // 7 offenders of that run (fingertips 4.8 and 3.0 mm from an object on the approach), took
    // their places. That evening grasps going deeper where the friction score says so, and the
    // fingers' close checked against the table, changed the plans of 9, 352 and 355 (contact
    // only, 9 now keeps 8.0 mm); 266 and 268, the two offenders of the first 300 contact-only
    // tables, took their places. On 2026-12-24, later, boxes modelled to their top face's plane
    // and scored with the pressed finger's second contact changed 266's grasp (contact only, it
    // now keeps 29.5 mm); 320, the first offender of that run after 268 (7 in 1000), took its
    // place. The scenes are drawn from a catalogue that includes ../shared's YCB meshes.
    let Some(shared) = crate::common::shared_dir() else {
        crate::common::skip_without_shared("the soak's clearance regression scenes");
        return;
    };
    let robot = primgrasp_robot::Robot::builtin_mico().unwrap();
    let meshes = &shared.join("data/meshes");
    for seed in [268, 320, 906] {
        let run = |clearance_m| {
            let p = primgrasp::soak::SoakParams {
                scenes: 1,
                seed,
                clearance_m,
                ..Default::default()
            };
            primgrasp::soak::run(&robot, &p, meshes, || {}).unwrap()[0]
                .outcome
                .clone()
        };
        match run(0.0) {
            primgrasp::soak::SoakOutcome::Invalid {
                problem,
                min_clearance_m,
            } => {
                assert!(
                    problem.contains("(margin 5.0 mm)"),
                    "seed {seed}: {problem}"
                );
                assert!(min_clearance_m < 0.005, "seed {seed}: {min_clearance_m}");
            }
            other => panic!("seed {seed}, contact only: {other:?}"),
        }
        match run(primgrasp_plan::DEFAULT_CLEARANCE_M) {
            primgrasp::soak::SoakOutcome::Valid { clearance_m } => {
                assert!(clearance_m >= 0.005, "seed {seed}: {clearance_m}")
            }
            other => panic!("seed {seed}, 5 mm clearance: {other:?}"),
        }
    }
}

#[test]
fn soak_tables_hold_no_two_objects_that_overlap() {
    // The soak draws objects 14 cm apart and, since 2026-12-24, with footprints a centimetre
    // clear of each other: a lying 19 cm can reaches 9.5 cm from its centre, and solids that
    // overlap are pushed apart by the physics (one flew 6 m). Before, 39 of the first 400
    // tables had such a pair, 3 of them among these 60 seeds (34, 53, 55). The YCB meshes join
    // the catalogue when ../shared is there.
    let robot = primgrasp_robot::Robot::builtin_mico().unwrap();
    let meshes = crate::common::shared_dir()
        .map(|s| s.join("data/meshes"))
        .unwrap_or_else(|| std::path::PathBuf::from("no-meshes"));
    let mut pairs = 0;
    for seed in 1..=60 {
        let draw = primgrasp::soak::scene(&robot, &meshes, seed).unwrap();
        let feet: Vec<_> = draw
            .setup
            .spec
            .objects
            .iter()
            .map(|o| o.footprint(std::path::Path::new(".")).unwrap())
            .collect();
        for i in 0..feet.len() {
            for j in 0..i {
                pairs += 1;
                assert!(
                    !feet[i].overlaps(&feet[j], primgrasp::soak::MIN_GAP_M - 1e-9),
                    "seed {seed}: {} and {} overlap: {:?} {:?}",
                    draw.names[i],
                    draw.names[j],
                    feet[i],
                    feet[j]
                );
            }
        }
    }
    // Most tables hold more than one object.
    assert!(pairs > 50, "{pairs} pairs");
}
