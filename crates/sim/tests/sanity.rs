//! The simulator's sanity checks (issue: "the physics is trustworthy"): each has a known answer
//! and fails for the right reason.

#![allow(clippy::unwrap_used, clippy::expect_used)]
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use primgrasp_robot::Robot;
use primgrasp_sim::*;
use primgrasp_synth::SceneSpec;

fn robot() -> (Robot, LinkHulls) {
    let r = Robot::builtin_mico().unwrap();
    let h = LinkHulls::load(&r).unwrap();
    (r, h)
}

fn scene(objects: &str) -> SimScene {
    let spec = SceneSpec::from_toml(objects, "test.toml", std::path::Path::new(".")).unwrap();
    SimScene::new(&spec, &mut ShapeCache::default()).unwrap()
}

/// A horizontal-ish side grasp of an upright cylinder at `c` (the axis point at grasp height):
/// the fingertips 1 cm past the axis, closing across it; the first approach azimuth and tilt
/// (within the side grasp's TSR: ±30° about the axis, ±15° down) that the arm reaches.
fn side_grasp(
    robot: &Robot,
    c: Point3<f64>,
    r: f64,
    shift: Vector3<f64>,
) -> (Isometry3<f64>, ScriptedPick) {
    side_grasp_at(robot, c, r, 0.01, 0.04, shift)
}

/// [`side_grasp`] with the fingertips `r + past` beyond `c` and the tool `back` behind them.
fn side_grasp_at(
    robot: &Robot,
    c: Point3<f64>,
    r: f64,
    past: f64,
    back: f64,
    shift: Vector3<f64>,
) -> (Isometry3<f64>, ScriptedPick) {
    let start = robot.named("Home").unwrap();
    for tilt in [0.0f64, 5.0, 10.0, 15.0] {
        for az in [0.0f64, 10.0, -10.0, 20.0, -20.0, 30.0, -30.0] {
            let away = c.coords.xy().normalize();
            let (s, co) = az.to_radians().sin_cos();
            let hz = Vector3::new(away.x * co - away.y * s, away.x * s + away.y * co, 0.0);
            let app =
                (hz * tilt.to_radians().cos() - Vector3::z() * tilt.to_radians().sin()).normalize();
            let x = Vector3::z().cross(&hz).normalize();
            let rot =
                Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, app.cross(&x), app]));
            let tip = c + app * (r + past);
            let tool = Isometry3::from_parts(
                Translation3::from(tip.coords - app * back + shift),
                UnitQuaternion::from_rotation_matrix(&rot),
            );
            if let Ok(p) = scripted_pick(robot, &start, &tool, 1.2, 0.1, 0.1, 0) {
                return (tool, p);
            }
        }
    }
    panic!("no reachable side grasp of the cylinder at {c}");
}

fn run(
    robot: &Robot,
    hulls: &LinkHulls,
    s: &SimScene,
    p: &ScriptedPick,
    params: &SimParams,
) -> SimReport {
    let t = Trajectory {
        points: &p.points,
        dt_s: p.dt_s,
        close_time_s: p.close_time_s,
    };
    simulate(robot, hulls, s, &t, 0, params).unwrap()
}

/// A 6.6 cm can, 9 cm tall, 0.35 kg.
const CAN: &str = "[[objects]]\nkind = \"cylinder\"\nposition = [0.45, 0.0]\nradius = 0.033\nheight = 0.09\nmass = 0.35\n";

#[test]
fn resting_objects_stay_put_for_5_s() {
    let (robot, hulls) = robot();
    let s = scene(
        "[[objects]]\nkind = \"cylinder\"\nposition = [0.45, 0.0]\nradius = 0.033\nheight = 0.10\nmass = 0.35\n\
         [[objects]]\nkind = \"sphere\"\nposition = [0.40, 0.2]\nradius = 0.035\n\
         [[objects]]\nkind = \"box\"\nposition = [0.40, -0.2]\nsize = [0.06, 0.16, 0.20]\nyaw_deg = 20\n\
         [[objects]]\nkind = \"mug\"\nposition = [0.6, 0.1]\nradius = 0.04\nheight = 0.1\n\
         [[objects]]\nkind = \"cylinder\"\nposition = [0.6, -0.15]\nradius = 0.03\nheight = 0.15\nlying = true\nyaw_deg = 30\n",
    );
    let home = robot.named("Home").unwrap();
    let points = vec![home; 501];
    let t = Trajectory {
        points: &points,
        dt_s: 0.01,
        close_time_s: 100.0,
    };
    let params = SimParams {
        hold_s: 0.0,
        ..SimParams::default()
    };
    let rep = simulate(&robot, &hulls, &s, &t, 0, &params).unwrap();
    let last = rep.frames.last().unwrap();
    for (i, o) in s.objects.iter().enumerate() {
        let start = o.solid.base_from_body;
        let p = last.objects[i];
        let now = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::new_normalize(nalgebra::Quaternion::new(p[6], p[3], p[4], p[5])),
        );
        let moved = (now.translation.vector - start.translation.vector).norm();
        let turned = now.rotation.angle_to(&start.rotation).to_degrees();
        assert!(
            moved < 0.001 && turned < 0.5,
            "object {i} moved {:.2} mm, turned {turned:.2}°",
            moved * 1e3
        );
    }
    assert!((rep.duration_s - 5.0).abs() < 0.01);
}

#[test]
fn the_nominal_side_grasp_of_a_can_holds_and_misses_when_moved() {
    let (robot, hulls) = robot();
    let s = scene(CAN);
    let (_, p) = side_grasp(
        &robot,
        Point3::new(0.45, 0.0, 0.045),
        0.033,
        Vector3::zeros(),
    );
    let rep = run(&robot, &hulls, &s, &p, &SimParams::default());
    assert_eq!(rep.outcome, Outcome::Held, "{}", rep.detail);
    assert!(rep.lift_height_m > 0.08, "{}", rep.lift_height_m);
    // 1 N·m on fingers that touch 4–9 cm from their joints: 10–25 N each.
    assert!(
        rep.grip_force_n.iter().all(|f| (5.0..40.0).contains(f)),
        "{:?}",
        rep.grip_force_n
    );
    // Moved 6 cm sideways, across the fingers' width (tool y, up for this side grasp), the
    // fingers close just above the 9 cm can: missed.
    let (tool, _) = side_grasp(
        &robot,
        Point3::new(0.45, 0.0, 0.045),
        0.033,
        Vector3::zeros(),
    );
    let (_, p) = side_grasp(
        &robot,
        Point3::new(0.45, 0.0, 0.045),
        0.033,
        tool.rotation * Vector3::y() * 0.06,
    );
    let rep = run(&robot, &hulls, &s, &p, &SimParams::default());
    assert_eq!(rep.outcome, Outcome::Missed, "{}", rep.detail);
    assert!(rep.lift_height_m.abs() < 0.002, "{}", rep.lift_height_m);
}

#[test]
fn the_default_contacts_hold_the_can_with_the_fingers_sinking_about_a_millimetre() {
    // A can does not let a finger sink in: at the default contact stiffness (120 Hz, the grip
    // solved with 32 substeps) the nominal side grasp holds and the deepest contact at the lift
    // stays within 1.5 mm (measured 1.1 mm: about a rubber pad's compliance under 15-20 N).
    // rapier's own softness (30 Hz) lets the same grip sink several times deeper.
    let (robot, hulls) = robot();
    let s = scene(CAN);
    let (_, p) = side_grasp(
        &robot,
        Point3::new(0.45, 0.0, 0.045),
        0.033,
        Vector3::zeros(),
    );
    let rep = run(&robot, &hulls, &s, &p, &SimParams::default());
    assert_eq!(rep.outcome, Outcome::Held, "{}", rep.detail);
    assert!(
        rep.finger_penetration_m > 0.0 && rep.finger_penetration_m < 0.0015,
        "{} m",
        rep.finger_penetration_m
    );
    let soft = SimParams {
        contact_hz: 30.0,
        ..SimParams::default()
    };
    let soft = run(&robot, &hulls, &s, &p, &soft);
    eprintln!(
        "finger penetration: {:.2} mm at 30 Hz, {:.2} mm at 120 Hz",
        soft.finger_penetration_m * 1e3,
        rep.finger_penetration_m * 1e3
    );
    assert!(
        soft.finger_penetration_m > 2.0 * rep.finger_penetration_m,
        "30 Hz {} m vs default {} m",
        soft.finger_penetration_m,
        rep.finger_penetration_m
    );
}

#[test]
fn a_heavy_bottle_slips_at_low_friction() {
    let (robot, hulls) = robot();
    let s = scene("[[objects]]\nkind = \"cylinder\"\nposition = [0.45, 0.0]\nradius = 0.033\nheight = 0.19\nmass = 0.6\n");
    let (_, p) = side_grasp(
        &robot,
        Point3::new(0.45, 0.0, 0.08),
        0.033,
        Vector3::zeros(),
    );
    let rep = run(
        &robot,
        &hulls,
        &s,
        &p,
        &SimParams {
            friction: 0.05,
            ..SimParams::default()
        },
    );
    // At μ = 0.05 the fingers cannot carry 5.9 N with 2 × 25 N of grip (they would need
    // μ ≥ 0.12): the bottle slides out between them as they rise (or, with μ = 0.05 on the
    // table too, squeezes out sideways before the lift).
    assert!(
        matches!(rep.outcome, Outcome::Slipped | Outcome::Missed),
        "{:?}: {}",
        rep.outcome,
        rep.detail
    );
    assert!(rep.lift_height_m < 0.05, "{}", rep.lift_height_m);
    // The same grasp at the default μ holds: the slip is the friction's.
    let rep = run(&robot, &hulls, &s, &p, &SimParams::default());
    assert_eq!(rep.outcome, Outcome::Held, "{}", rep.detail);
}

#[test]
fn a_box_wider_than_the_opening_is_not_held() {
    let (robot, hulls) = robot();
    // 0.16 m across the closing axis (y here): wider than the 0.122 m opening.
    let s = scene("[[objects]]\nkind = \"box\"\nposition = [0.45, 0.0]\nsize = [0.06, 0.16, 0.10]\nmass = 0.3\n");
    let (_, p) = side_grasp(&robot, Point3::new(0.45, 0.0, 0.05), 0.03, Vector3::zeros());
    let rep = run(&robot, &hulls, &s, &p, &SimParams::default());
    assert_ne!(rep.outcome, Outcome::Held, "{}", rep.detail);
}

#[test]
fn the_same_inputs_give_bit_identical_results() {
    let (robot, hulls) = robot();
    let s = scene(CAN);
    let (_, p) = side_grasp(
        &robot,
        Point3::new(0.45, 0.0, 0.05),
        0.033,
        Vector3::zeros(),
    );
    let a = run(&robot, &hulls, &s, &p, &SimParams::default());
    let b = run(&robot, &hulls, &s, &p, &SimParams::default());
    assert_eq!(a, b);
    assert!(!a.frames.is_empty());
}

/// The root cause of the wide cans' slips (the grasp issue's table): two fingers let an object
/// turn about the line between their contacts, and the MICO's splayed faces touch a 9 cm can
/// about 2 cm behind its axis, so gravity turns a can gripped level with its centre of mass out
/// of the hand, while one gripped well above it hangs from the contact line. A 9 cm, 16 cm,
/// 0.4 kg can (the Coffeemate), the same side grasp at two heights.
#[test]
fn a_wide_can_gripped_level_with_its_centre_of_mass_turns_out_above_it_hangs() {
    let (robot, hulls) = robot();
    let s = scene(
        "[[objects]]\nkind = \"cylinder\"\nposition = [0.45, 0.0]\nradius = 0.045\nheight = 0.16\nmass = 0.4\n",
    );
    // Where the grasp rule puts the tool for a 9 cm width: the splayed fingertips as far past
    // the axis as the palm's clearance lets them.
    let g = primgrasp_grasp::Gripper::MICO;
    let past = g.depth_margin.min(g.reach_at(0.09) - 0.045);
    let back = g.tip_depth(0.09);
    let at = |z: f64| {
        let c = Point3::new(0.45, 0.0, z);
        let (_, p) = side_grasp_at(&robot, c, 0.0, past, back, Vector3::zeros());
        run(&robot, &hulls, &s, &p, &SimParams::default())
    };
    let level = at(0.08);
    // Turned out and fallen: it ends below its start height.
    assert_eq!(level.outcome, Outcome::Slipped, "{}", level.detail);
    assert!(level.lift_height_m < 0.0, "{}", level.lift_height_m);
    // The grasp rule's height: the fingers' upper edge 1 cm under the top.
    let above = at(0.16 - g.finger_width / 2.0 - primgrasp_grasp::SIDE_TOP_MARGIN);
    assert_eq!(above.outcome, Outcome::Held, "{}", above.detail);
    assert!(above.slip_m < 0.01, "{}", above.slip_m);
}

#[test]
fn a_disturbed_neighbour_names_what_pushed_it_first() {
    // A light 4 cm box standing 1 mm beside the can, across the side grasp's closing axis: a
    // finger closing round the can meets the box's face and shoves it aside. The report says
    // which finger pushed it first (with more than the 0.5 N a collision takes; the box and the
    // can share a contact rapier predicts a millimetre ahead from the first step, which pushes
    // with next to nothing).
    let (robot, hulls) = robot();
    let s = scene(&format!(
        "{CAN}[[objects]]\nkind = \"box\"\nposition = [0.45, 0.054]\nsize = [0.04, 0.04, 0.12]\nmass = 0.05\n"
    ));
    let (_, p) = side_grasp(
        &robot,
        Point3::new(0.45, 0.0, 0.045),
        0.033,
        Vector3::zeros(),
    );
    let rep = run(&robot, &hulls, &s, &p, &SimParams::default());
    assert_eq!(rep.outcome, Outcome::Disturbed, "{}", rep.detail);
    assert!(
        rep.detail.starts_with("object 1 moved")
            && rep
                .detail
                .contains("(first pushed by m1n6s200_link_finger_"),
        "{}",
        rep.detail
    );
    // When the finger arrives, not at the first step.
    let at: f64 = rep
        .detail
        .rsplit(" at ")
        .next()
        .and_then(|t| t.trim_end_matches(" s)").parse().ok())
        .unwrap();
    assert!(at > 1.0, "{}", rep.detail);
}
