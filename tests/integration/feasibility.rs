//! Feasibility on synthetic scenes with known answers (scenes/feasibility_*.toml), and the
//! `ik` / `feasible` command-line contract.
use crate::common::{bin, run_json, run_ok, temp_dir};
use nalgebra::Point3;
use primgrasp::pipeline::detect;
use primgrasp_grasp::{GraspKind, Gripper};
use primgrasp_plan::{scene_world, Checker, FeasibilityParams, Reason, Verdict};
use primgrasp_robot::Robot;
use primgrasp_synth::{render, SceneSpec};
use std::path::Path;

fn mico() -> Robot {
    Robot::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/mico")).unwrap()
}

/// `scenes/<scene_file>` rendered with noise `seed` and detected at the default settings.
fn detected(
    scene_file: &str,
    seed: u64,
) -> (
    primgrasp_synth::Scan,
    primgrasp_segment::TableScene,
    Vec<primgrasp::report::Detection>,
) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(scene_file);
    detected_spec(&SceneSpec::read(&p).unwrap(), seed)
}

/// `spec` rendered with noise `seed` and detected at the default settings.
fn detected_spec(
    spec: &SceneSpec,
    seed: u64,
) -> (
    primgrasp_synth::Scan,
    primgrasp_segment::TableScene,
    Vec<primgrasp::report::Detection>,
) {
    let scan = render(spec, seed).unwrap();
    let (scene, det, _) = detect(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &Default::default(),
        &Default::default(),
        &Gripper::MICO,
    )
    .unwrap();
    (scan, scene, det)
}

/// Verdicts per ground-truth object (in scene-file order): (kind, label, verdict). `drop`
/// removes the obstacle of a ground-truth object from the collision world.
fn verdicts_without(
    scene_file: &str,
    seed: u64,
    drop: Option<usize>,
) -> Vec<Vec<(GraspKind, &'static str, Verdict)>> {
    let (scan, scene, det) = detected(scene_file, seed);
    assert_eq!(
        scene.objects.len(),
        scan.truth.objects.len(),
        "{scene_file}"
    );
    let robot = mico();
    let params = FeasibilityParams::default();
    // Detected object of each ground-truth object, by nearest centroid on the table.
    let ids: Vec<usize> = scan
        .truth
        .objects
        .iter()
        .map(|t| {
            let c = Point3::new(t.base_from_object[0], t.base_from_object[1], 0.0);
            scene
                .objects
                .iter()
                .min_by(|a, b| {
                    let da = (Point3::new(a.centroid.x, a.centroid.y, 0.0) - c).norm();
                    let db = (Point3::new(b.centroid.x, b.centroid.y, 0.0) - c).norm();
                    da.total_cmp(&db)
                })
                .unwrap()
                .id
        })
        .collect();
    let mut world = scene_world(&scan.cloud, &scene, params.table_thickness).unwrap();
    if let Some(k) = drop {
        world
            .obstacles
            .retain(|o| o.kind != primgrasp_world::ObstacleKind::Object(ids[k]));
    }
    let checker = Checker::new(&robot, world, Gripper::MICO, params);
    ids.iter()
        .map(|&id| {
            let (o, d) = scene
                .objects
                .iter()
                .zip(&det)
                .find(|(o, _)| o.id == id)
                .unwrap();
            let (shape, grasps) = d.as_ref().expect("classified");
            grasps
                .iter()
                .enumerate()
                .map(|(k, g)| (g.kind, g.label, checker.check(o.id, g, shape, k as u64)))
                .collect()
        })
        .collect()
}

fn verdicts(scene_file: &str, seed: u64) -> Vec<Vec<(GraspKind, &'static str, Verdict)>> {
    verdicts_without(scene_file, seed, None)
}

fn assert_feasible_and_valid(robot: &Robot, v: &Verdict, what: &str) {
    match v {
        Verdict::Feasible {
            q,
            pregrasp_q,
            tool,
            ..
        } => {
            assert!(robot.arm.within_limits(q, 0.0), "{what}: {q:?}");
            assert!(robot.arm.within_limits(pregrasp_q, 0.0), "{what}");
            let reached = robot.arm.fk(q);
            assert!((reached.translation.vector - tool.translation.vector).norm() < 1e-9);
            // The pre-grasp is 10 cm back along the approach.
            let pre = robot.arm.fk(pregrasp_q);
            let back = tool.translation.vector - tool.rotation * nalgebra::Vector3::z() * 0.10;
            assert!((pre.translation.vector - back).norm() < 1e-4, "{what}");
        }
        Verdict::Rejected { reason, detail, .. } => {
            panic!("{what}: rejected ({reason:?}: {detail})")
        }
    }
}

#[test]
fn object_beyond_reach_is_out_of_reach_and_the_near_one_is_feasible() {
    let robot = mico();
    for seed in [0, 1] {
        let v = verdicts("feasibility_reach.toml", seed);
        assert!(!v[0].is_empty() && !v[1].is_empty());
        for (kind, label, verdict) in &v[0] {
            assert_feasible_and_valid(&robot, verdict, &format!("near can {kind:?} {label}"));
        }
        for (kind, label, verdict) in &v[1] {
            assert_eq!(
                verdict.reason(),
                Some(Reason::OutOfReach),
                "far can {kind:?} {label}: {verdict:?}"
            );
        }
    }
}

#[test]
fn can_behind_a_taller_box_side_blocked_top_free() {
    let robot = mico();
    for seed in [0, 1] {
        let v = verdicts("feasibility_occluded.toml", seed);
        let can = &v[1];
        let side = can
            .iter()
            .find(|g| g.0 == GraspKind::Side)
            .expect("side grasp");
        let top = can
            .iter()
            .find(|g| g.0 == GraspKind::Top)
            .expect("top grasp");
        match &side.2 {
            Verdict::Rejected { reason, detail, .. } => assert!(
                matches!(
                    reason,
                    Reason::CollisionAtGrasp | Reason::CollisionAtPregrasp
                ),
                "{reason:?}: {detail}"
            ),
            f => panic!("side grasp behind the box should be blocked, got {f:?}"),
        }
        assert_feasible_and_valid(&robot, &top.2, "top grasp over the box");
        // It is the box that blocks: without it the same side grasp is feasible.
        let free = verdicts_without("feasibility_occluded.toml", seed, Some(0));
        let side = free[1]
            .iter()
            .find(|g| g.0 == GraspKind::Side)
            .expect("side grasp");
        assert_feasible_and_valid(&robot, &side.2, "side grasp with the box removed");
    }
}

#[test]
fn box_wider_than_the_gripper_is_too_wide() {
    let v = verdicts("feasibility_wide_box.toml", 0);
    assert!(!v[0].is_empty());
    for (kind, label, verdict) in &v[0] {
        assert_eq!(
            verdict.reason(),
            Some(Reason::TooWide),
            "{kind:?} {label}: {verdict:?}"
        );
    }
}

#[test]
fn feasible_cli_reports_every_grasp_with_a_verdict() {
    let dir = temp_dir("feasible-cli");
    let pcd = dir.join("reach.pcd");
    let out = run_ok(
        bin()
            .args(["synth", "scenes/feasibility_reach.toml", "--out"])
            .arg(&pcd)
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let pose = text
        .lines()
        .find_map(|l| l.strip_prefix("camera pose: --camera-pose "))
        .unwrap();
    let j = run_json(
        bin()
            .arg("feasible")
            .arg(&pcd)
            .args(["--camera-pose", pose, "--json"])
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")),
    );
    assert_eq!(j["robot"]["tip_link"], "m1n6s200_end_effector");
    let mut n = 0;
    for o in j["objects"].as_array().unwrap() {
        for g in o["grasps"].as_array().unwrap() {
            let f = &g["feasibility"];
            n += 1;
            match f["verdict"].as_str().unwrap() {
                "feasible" => assert_eq!(f["q"].as_array().unwrap().len(), 6),
                "rejected" => {
                    assert!(f["reason"].is_string() && f["detail"].is_string(), "{f}")
                }
                v => panic!("verdict {v}"),
            }
        }
    }
    assert!(n >= 4);
}

#[test]
fn ik_cli_solves_a_poses_file_and_names_bad_entries() {
    let dir = temp_dir("ik-cli");
    let robot = mico();
    let q = [0.4, 2.6, 1.4, 0.8, 1.0, -0.5];
    let t = primgrasp_cloud::frames::pose_to_xyz_xyzw(&robot.arm.fk(&q));
    let file = dir.join("poses.json");
    std::fs::write(
        &file,
        serde_json::to_string(&vec![t.to_vec(), vec![2.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0]]).unwrap(),
    )
    .unwrap();
    let j = run_json(bin().args(["ik", "--json", "--poses"]).arg(&file));
    assert_eq!(j["tip_link"], "m1n6s200_end_effector");
    assert_eq!(j["joint_names"].as_array().unwrap().len(), 6);
    assert_eq!(j["timings_ms"].as_array().unwrap().len(), 2);
    let sol: Vec<f64> = serde_json::from_value(j["solutions"][0].clone()).unwrap();
    let reached = robot.arm.fk(&sol);
    assert!(primgrasp_robot::ik::within_tolerance(
        &reached,
        &robot.arm.fk(&q),
        1e-5
    ));
    assert!(j["solutions"][1].is_null(), "2 m away is out of reach");

    // A quaternion 1e-4 off unit length is normalised with a warning; 0.1 off is rejected.
    let s = format!(
        "{},{},{},{},{},{},{}",
        t[0],
        t[1],
        t[2],
        t[3] * 1.0001,
        t[4] * 1.0001,
        t[5] * 1.0001,
        t[6] * 1.0001
    );
    let out = bin().args(["ik", "--pose", &s]).output().unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("normalised"));
    std::fs::write(&file, "[[0.3, 0, 0.3, 0, 0, 0, 1.1]]").unwrap();
    let out = bin()
        .args(["ik", "--json", "--poses"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("poses.json[0]") && err.contains("norm"),
        "{err}"
    );
    std::fs::write(&file, "[[0.3, 0, 0.3]]").unwrap();
    let out = bin()
        .args(["ik", "--json", "--poses"])
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("poses.json[0]") && err.contains("7 numbers"),
        "{err}"
    );
    // A missing robot folder is named.
    let out = bin()
        .args(["ik", "--pose", &s, "--robot", "/nonexistent/robot"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("/nonexistent/robot"),
        "{err}"
    );
}

#[test]
fn same_seed_same_verdicts() {
    let key = |v: &Vec<Vec<(GraspKind, &'static str, Verdict)>>| -> Vec<(Option<Reason>, Option<Vec<f64>>)> {
        v.iter()
            .flatten()
            .map(|(_, _, x)| match x {
                Verdict::Feasible { q, .. } => (None, Some(q.clone())),
                Verdict::Rejected { reason, .. } => (Some(*reason), None),
            })
            .collect()
    };
    let a = verdicts("feasibility_occluded.toml", 2);
    let b = verdicts("feasibility_occluded.toml", 2);
    assert_eq!(key(&a), key(&b));
}

/// Each feasible verdict carries the friction its grasp needs at the pose reached: the grasp
/// carried there (`feasible::grasp_at`) and scored, the grasp's own `mu_required` where that
/// pose is the nominal one. Weighing more poses inside the TSR (`robust_poses`, default 4)
/// never keeps one needing more than the first found, and on these scenes finds less for some
/// grasp whose nominal pose could not be used.
#[test]
fn a_pose_off_the_nominal_is_weighed_by_the_friction_the_grasp_needs_there() {
    use primgrasp_grasp::robustness::mu_required;
    use primgrasp_plan::feasible::grasp_at;
    let robot = mico();
    let (mut off_nominal, mut improved) = (0, 0);
    for file in [
        "feasibility_reach.toml",
        "feasibility_occluded.toml",
        "four_objects.toml",
        "mug_and_lying_can.toml",
        "tabletop_three.toml",
        "tall_obstacle.toml",
    ] {
        let (scan, scene, det) = detected(file, 1);
        let checker = |robust_poses| {
            let params = FeasibilityParams {
                robust_poses,
                ..FeasibilityParams::default()
            };
            let world = scene_world(&scan.cloud, &scene, params.table_thickness).unwrap();
            Checker::new(&robot, world, Gripper::MICO, params)
        };
        let (first, weighed) = (checker(0), checker(4));
        for (o, d) in scene.objects.iter().zip(&det) {
            let Ok((shape, grasps)) = d else { continue };
            for (k, g) in grasps.iter().enumerate() {
                let what = format!("{file}: object {} grasp {k} ({})", o.id, g.label);
                let a = first.check(o.id, g, shape, k as u64);
                let b = weighed.check(o.id, g, shape, k as u64);
                let (
                    Verdict::Feasible {
                        tool: ta,
                        mu_required: ma,
                        ..
                    },
                    Verdict::Feasible {
                        tool: tb,
                        mu_required: mb,
                        ..
                    },
                ) = (&a, &b)
                else {
                    assert_eq!(a.is_feasible(), b.is_feasible(), "{what}");
                    continue;
                };
                for (t, m) in [(ta, ma), (tb, mb)] {
                    // The verdict's μ is its pose's; at the nominal pose it keeps the grasp's
                    // own, which the pose reached (the nominal to IK's tolerance) agrees with
                    // but for the last digits the contact trace moves by.
                    let at = mu_required(&grasp_at(g, t), shape, &Gripper::MICO);
                    let own = m == &g.mu_required && ((at - m).abs() < 1e-3 * m.max(1.0));
                    assert!(
                        at == *m || own || (at.is_nan() && m.is_nan()),
                        "{what}: {at} at the pose reached, {m} in the verdict, {} nominal",
                        g.mu_required
                    );
                }
                assert!(
                    mb <= ma,
                    "{what}: weighing kept μ {mb} over the first's {ma}"
                );
                if ta != tb {
                    off_nominal += 1;
                }
                if mb < ma {
                    improved += 1;
                }
            }
        }
    }
    eprintln!("{off_nominal} grasps moved, {improved} to a pose needing less friction");
    assert!(improved > 0, "no grasp found a less demanding pose");
}

/// Where the nominal pose's hand stands within the clearance of the target it closes on (the
/// palm over the noisy top of a lying can: here with the clearance raised from 5 to 28 mm so
/// that it does), the pose taken is the nominal one backed off along the approach by half or all
/// of the TSR's depth tolerance: centred over the can and square to it, not slid along its axis
/// or rolled about it as the region's other poses are. At the default clearance the nominal
/// pose itself is taken.
#[test]
fn a_nominal_pose_too_near_its_target_backs_off_along_the_approach() {
    use nalgebra::Vector3;
    let robot = mico();
    let (scan, scene, det) = detected("mug_and_lying_can.toml", 1);
    let mut seen = 0;
    for (clearance, backs_off) in [(0.005, false), (0.028, true)] {
        let params = FeasibilityParams {
            clearance,
            ..FeasibilityParams::default()
        };
        let depth = params.tsr.depth;
        let world = scene_world(&scan.cloud, &scene, params.table_thickness).unwrap();
        let checker = Checker::new(&robot, world, Gripper::MICO, params);
        for (o, d) in scene.objects.iter().zip(&det) {
            let Ok((shape, grasps)) = d else { continue };
            for (k, g) in grasps.iter().enumerate() {
                if g.label != "top-lateral" {
                    continue;
                }
                let Verdict::Feasible { tool, .. } = checker.check(o.id, g, shape, k as u64) else {
                    panic!(
                        "clearance {clearance}: object {} grasp {k} not feasible",
                        o.id
                    );
                };
                let back = g.base_from_tool.inverse() * tool;
                let t = back.translation.vector;
                let want: &[f64] = if backs_off {
                    &[depth / 2.0, depth]
                } else {
                    &[0.0]
                };
                assert!(
                    want.iter()
                        .any(|b| (t - Vector3::new(0.0, 0.0, -b)).norm() < 1e-4)
                        && back.rotation.angle() < 1e-3,
                    "clearance {clearance}: object {}: moved {t:?}, turned {} rad",
                    o.id,
                    back.rotation.angle()
                );
                seen += 1;
            }
        }
    }
    assert_eq!(
        seen, 2,
        "the lying can's top-lateral grasp, at each clearance"
    );
}

/// The fingers must close on the target without meeting the table on the way: a lying can's
/// top-lateral grasp at its nominal pose closes clear of it, and the same pose rolled 15° about
/// the can's axis (a hand tilted within its TSR), whose open fingers stand clear of the table,
/// drives the lower finger into it as it closes (`Checker::closing_contact`); `check` does not
/// take such a pose.
#[test]
fn the_fingers_close_on_the_target_without_meeting_the_table() {
    use nalgebra::{Isometry3, UnitQuaternion, Vector3};
    use primgrasp_robot::{IkOptions, IkSolver};
    use primgrasp_world::{Contact, ObstacleKind};
    let robot = mico();
    let (scan, scene, det) = detected("mug_and_lying_can.toml", 1);
    let params = FeasibilityParams::default();
    let world = scene_world(&scan.cloud, &scene, params.table_thickness).unwrap();
    let checker = Checker::new(&robot, world, Gripper::MICO, params);
    let mut seen = 0;
    for (o, d) in scene.objects.iter().zip(&det) {
        let Ok((shape, grasps)) = d else { continue };
        for (k, g) in grasps.iter().enumerate() {
            if g.label != "top-lateral" {
                continue;
            }
            let Verdict::Feasible { q, tool, .. } = checker.check(o.id, g, shape, k as u64) else {
                panic!("object {} grasp {k} not feasible", o.id);
            };
            assert!(
                checker.closing_contact(&q, o.id, g.width).is_none(),
                "{:?}",
                checker.closing_contact(&q, o.id, g.width)
            );
            // Rolled about the tool's y axis (across the closing axis, along the can's): 10°
            // still closes clear; at 15° either way the lower fingertip, 1 cm above the table
            // at the nominal pose, reaches it as the fingers close.
            for (deg, hits) in [
                (10.0f64, false),
                (-10.0, false),
                (15.0, true),
                (-15.0, true),
            ] {
                let rolled = tool
                    * Isometry3::from_parts(
                        Default::default(),
                        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), deg.to_radians()),
                    );
                // Seeded, and bounded by attempts rather than the default 5 ms, so that the
                // test does not depend on the machine's speed.
                let mut ik = IkSolver::new(
                    &robot.arm,
                    IkOptions {
                        budget: std::time::Duration::from_secs(10),
                        max_attempts: 400,
                        seed: 1,
                        ..IkOptions::default()
                    },
                );
                let q2 = ik.solve(&rolled, &q).expect("IK for the rolled pose");
                let open = checker.contact_at(&q2, Some(o.id));
                assert!(open.is_none(), "rolled {deg}°, fingers open: {open:?}");
                let c = checker.closing_contact(&q2, o.id, g.width);
                let on_table = matches!(
                    &c,
                    Some(Contact::World {
                        obstacle: ObstacleKind::Table,
                        link
                    }) if link.contains("finger")
                );
                assert!(
                    on_table == hits && (hits || c.is_none()),
                    "rolled {deg}°: {c:?}"
                );
            }
            seen += 1;
        }
    }
    assert_eq!(seen, 1, "the lying can's top-lateral grasp");
}

/// A 3.5 cm soap box on a table 5.5 cm below the base, 50 cm out (`eval soak`, seed 8326): the
/// top grasp's nominal pose (fingertips at mid-face) is out of the arm's reach, and a pose found
/// inside the TSR instead keeps both fingertips as deep below the box's top as the nominal's
/// (the region may neither back off nor tilt the closing axis there). Before the bound, IK
/// landed 9.6 mm back, the pads on the box's top edge, and the box slipped out in the simulator.
#[test]
fn a_low_box_whose_nominal_is_out_of_reach_keeps_its_pads_on_the_face() {
    use nalgebra::Vector3;
    let top_z = -0.055_309;
    let text = format!(
        "[camera]\nposition = [-0.3, 0.0, {}]\nlook_at = [0.45, 0.0, {top_z}]\n\
         width = 640\nheight = 480\nfx = 525.0\nfy = 525.0\ncx = 319.5\ncy = 239.5\n\n\
         [table]\ncenter = [0.45, 0.0]\nsize = [1.0, 1.4]\nthickness = 0.04\ntop_z = {top_z}\n\
         floor_z = -0.75\n\n[noise]\nkinect = true\ndropout = 0.01\ngrazing_deg = 80.0\n\n\
         [[objects]]\nkind = \"box\"\nposition = [0.497083, 0.104423]\nelevation = 0.0\n\
         mass = 0.12\nsize = [0.09, 0.06, 0.035]\nyaw_deg = 90.0\n",
        top_z + 0.75
    );
    let spec = SceneSpec::from_toml(&text, "soap box", Path::new(".")).unwrap();
    let box_top = top_z + 0.035;
    let robot = mico();
    let mut off_nominal = 0;
    for seed in 1..=3 {
        let (scan, scene, det) = detected_spec(&spec, seed);
        let params = FeasibilityParams::default();
        let keep = params.tsr.pad_overlap;
        let world = scene_world(&scan.cloud, &scene, params.table_thickness).unwrap();
        let checker = Checker::new(&robot, world, Gripper::MICO, params);
        for (o, d) in scene.objects.iter().zip(&det) {
            let Ok((shape, grasps)) = d else { continue };
            for (k, g) in grasps.iter().enumerate() {
                if g.kind != GraspKind::Top {
                    continue;
                }
                let Verdict::Feasible { tool, .. } = checker.check(o.id, g, shape, k as u64) else {
                    continue;
                };
                // The fingertips where the fingers meet the box, carried to the pose reached.
                let moved = tool * g.base_from_tool.inverse();
                let x = g.base_from_tool.rotation * Vector3::x();
                let depth = g.g_p.z - g.g_p_prime.z;
                for tip in [
                    g.g_p_prime + x * (g.width / 2.0),
                    g.g_p_prime - x * (g.width / 2.0),
                ] {
                    let below = g.g_p.z - (moved * tip).z;
                    assert!(
                        below >= depth.min(keep) - 1e-6,
                        "seed {seed}: a fingertip {:.1} mm under the fitted top ({:.1} mm under \
                         the box's), the nominal's {:.1}",
                        below * 1e3,
                        (box_top - (moved * tip).z) * 1e3,
                        depth * 1e3
                    );
                }
                if (moved.translation.vector).norm() > 1e-6 || moved.rotation.angle() > 1e-6 {
                    off_nominal += 1;
                }
            }
        }
    }
    assert!(
        off_nominal >= 1,
        "no scan needed a pose off the nominal: the test no longer reaches the region's bound"
    );
}
