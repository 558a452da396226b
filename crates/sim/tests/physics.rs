//! The simulator's physics against analytic answers.

#![allow(clippy::unwrap_used, clippy::expect_used)]
use primgrasp_sim::{integration_parameters, SimParams};
use rapier3d_f64::math::Vector;
use rapier3d_f64::prelude::*;

/// A box of mass `m` squeezed between two pads, each pushed with `f` newtons; true when it hangs
/// on (drops less than 5 mm in 1 s).
fn pinch_holds(mu: f64, m: f64, f: f64) -> bool {
    pinch_holds_shape(mu, m, f, SharedShape::cuboid(0.03, 0.03, 0.03))
}

fn pinch_holds_shape(mu: f64, m: f64, f: f64, shape: SharedShape) -> bool {
    let params = SimParams {
        friction: mu,
        ..SimParams::default()
    };
    let mut w = PhysicsWorld::new();
    w.gravity = Vector::new(0.0, 0.0, -9.81);
    w.integration_parameters = integration_parameters(&params);
    // A held grip: the simulator's solver setting from the close on.
    w.integration_parameters.num_solver_iterations = params.grip_solver_iterations;
    let c = |s: SharedShape| ColliderBuilder::new(s).friction(mu).restitution(0.0);
    let ground = w.bodies.insert(RigidBodyBuilder::fixed());
    let obj = w
        .bodies
        .insert(RigidBodyBuilder::dynamic().translation(Vector::new(0.0, 0.0, 0.5)));
    w.colliders
        .insert_with_parent(c(shape).mass(m), obj, &mut w.bodies);
    for side in [-1.0, 1.0] {
        let pad = w
            .bodies
            .insert(RigidBodyBuilder::dynamic().translation(Vector::new(side * 0.04, 0.0, 0.5)));
        w.colliders.insert_with_parent(
            c(SharedShape::cuboid(0.01, 0.02, 0.02)).mass(0.02),
            pad,
            &mut w.bodies,
        );
        let j = PrismaticJointBuilder::new(Vector::X)
            .local_anchor1(Vector::new(side * 0.04, 0.0, 0.5))
            .motor_model(MotorModel::ForceBased)
            .motor_velocity(-side * 1.0, 1e3)
            .motor_max_force(f)
            .build();
        w.impulse_joints.insert(ground, pad, j, true);
    }
    for _ in 0..(1.0 / params.dt_s) as usize {
        w.step();
    }
    let z = w.bodies.get(obj).map(|b| b.translation().z).unwrap_or(0.0);
    0.5 - z < 0.005
}

#[test]
fn a_pinch_holds_when_two_mu_f_exceeds_mg() {
    let (m, f) = (0.3, 5.0);
    let critical = m * 9.81 / (2.0 * f);
    // The smallest μ on a 5 % grid that holds.
    let held: Vec<f64> = (4..=40)
        .map(|k| k as f64 * 0.025)
        .filter(|&mu| pinch_holds(mu, m, f))
        .collect();
    let first = held.first().copied().unwrap_or(f64::INFINITY);
    eprintln!("critical {critical:.3}, held from {first:.3}");
    assert!(
        (first - critical).abs() / critical <= 0.2,
        "critical μ {critical:.3}, held from {first:.3}"
    );
    assert!(pinch_holds(critical * 1.2, m, f));
    assert!(!pinch_holds(critical * 0.8, m, f));
}

/// A level table (its top at z = 0) in a world with the simulator's solver settings; every
/// collider, the table's included, with the contact hook's flag.
fn table_world() -> PhysicsWorld {
    let mut w = PhysicsWorld::new();
    w.gravity = Vector::new(0.0, 0.0, -9.81);
    w.integration_parameters = integration_parameters(&SimParams::default());
    let ground = w.bodies.insert(RigidBodyBuilder::fixed());
    w.colliders.insert_with_parent(
        collider(SharedShape::cuboid(0.5, 0.7, 0.02)).translation(Vector::new(0.45, 0.0, -0.02)),
        ground,
        &mut w.bodies,
    );
    w
}

/// μ 0.6, no bounce, with the contact hook's flag.
fn collider(s: SharedShape) -> ColliderBuilder {
    ColliderBuilder::new(s)
        .friction(0.6)
        .restitution(0.0)
        .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
}

/// A dynamic body of `mass` kg and `shape` at `at`, turned `yaw` about z, awake throughout.
fn awake_body(
    w: &mut PhysicsWorld,
    shape: SharedShape,
    mass: f64,
    at: Vector,
    yaw: f64,
) -> RigidBodyHandle {
    let b = w.bodies.insert(
        RigidBodyBuilder::dynamic()
            .pose(rapier3d_f64::math::Pose::from_parts(
                at,
                rapier3d_f64::math::Rotation::from_rotation_z(yaw),
            ))
            .ccd_enabled(true)
            .can_sleep(false),
    );
    w.colliders
        .insert_with_parent(collider(shape).mass(mass), b, &mut w.bodies);
    b
}

/// Steps `w` through 5 s, with the simulator's contact hook or with parry's contacts alone.
fn run_5_s(w: &mut PhysicsWorld, hook: bool) {
    for _ in 0..(5.0 / SimParams::default().dt_s).round() as usize {
        if hook {
            w.step_with_events(&primgrasp_sim::contact::CylinderOnFace, &());
        } else {
            w.step();
        }
    }
}

/// How far (mm) and how much (°) a body of `shape` (parry's axis y, turned `yaw` about z,
/// its centre `z` above a level table) moves in 5 s, awake throughout, with the simulator's
/// solver settings, with or without its contact hook.
fn drift_on_table(shape: SharedShape, z: f64, yaw: f64, hook: bool) -> (f64, f64) {
    let mut w = table_world();
    let start = Vector::new(0.6, -0.15, z);
    let obj = awake_body(&mut w, shape, 0.08, start, yaw);
    run_5_s(&mut w, hook);
    let b = &w.bodies[obj];
    let moved = (b.translation() - start).length() * 1e3;
    let turned = b
        .rotation()
        .angle_between(rapier3d_f64::math::Rotation::from_rotation_z(yaw))
        .to_degrees();
    (moved, turned)
}

#[test]
fn a_lying_can_stays_put_on_the_table_with_exact_contacts_and_rolls_on_parrys() {
    for yaw in [0.0f64, 30.0, -45.0] {
        let yaw = yaw.to_radians();
        // A 2 cm hairbrush handle and a 6.6 cm can, lying; then a box (its face on the table,
        // which the hook leaves to parry).
        for (what, shape, z) in [
            ("lying 2 cm rod", SharedShape::cylinder(0.1, 0.02), 0.02),
            ("lying can", SharedShape::cylinder(0.05, 0.033), 0.033),
        ] {
            let (moved, turned) = drift_on_table(shape.clone(), z, yaw, true);
            assert!(
                moved < 1.0 && turned < 0.5,
                "{what}, yaw {yaw:.2}: moved {moved:.2} mm, turned {turned:.2}° with the hook"
            );
            // parry's own contacts, regenerated every step, set it rolling: the reason for the
            // hook. Should a rapier or parry release fix this, this fails, and the hook can go.
            let (moved, _) = drift_on_table(shape, z, yaw, false);
            assert!(
                moved > 10.0,
                "{what}, yaw {yaw:.2}: only {moved:.2} mm without the hook"
            );
        }
        let (moved, turned) =
            drift_on_table(SharedShape::cuboid(0.045, 0.03, 0.0175), 0.0175, yaw, true);
        assert!(
            moved < 1.0 && turned < 0.5,
            "box: {moved:.2} mm, {turned:.2}°"
        );
    }
}

#[test]
fn a_rod_lying_on_a_box_stays_on_it_with_exact_contacts() {
    // A 20 × 10 × 5 cm box on the table and a 2 cm rod lying across its top, both awake.
    let run = |hook: bool| {
        let mut w = table_world();
        let cuboid = SharedShape::cuboid(0.1, 0.05, 0.025);
        awake_body(&mut w, cuboid, 0.3, Vector::new(0.6, 0.0, 0.025), 0.3);
        let start = Vector::new(0.6, 0.0, 0.07);
        let rod = awake_body(&mut w, SharedShape::cylinder(0.04, 0.02), 0.05, start, 0.3);
        run_5_s(&mut w, hook);
        (w.bodies[rod].translation() - start).length() * 1e3
    };
    // parry's contacts roll the rod off the box and the table (metres); the exact line contact
    // keeps it on, though it still creeps (7.6 mm here, turning 22°) while the box, on its own
    // soft contacts with the table, moves 0.1 mm: not traced further. A bound, not a zero.
    let with = run(true);
    assert!(
        with < 10.0,
        "the rod moved {with:.2} mm on the box with the hook"
    );
    let without = run(false);
    assert!(without > 100.0, "only {without:.2} mm without the hook");
}
