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
