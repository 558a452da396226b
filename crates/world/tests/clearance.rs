//! The collider's clearance: a link nearer an obstacle than the clearance is reported `Near`
//! with its distance, a farther one is free, and one in contact is `World` whatever the
//! clearance.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use primgrasp_robot::Robot;
use primgrasp_world::{Contact, ObstacleKind, RobotCollider, World};

/// A 4 cm cube centred `offset` m straight below `at`.
fn cube_below(at: &Isometry3<f64>, offset: f64) -> World {
    let mut w = World::default();
    let p = at.translation.vector - Vector3::z() * offset;
    w.add_box(
        ObstacleKind::Object(3),
        &Isometry3::from_parts(Translation3::from(p), UnitQuaternion::identity()),
        &Vector3::new(0.02, 0.02, 0.02),
    );
    w
}

#[test]
fn clearance_reports_nearness_and_contact_apart() {
    let robot = Robot::builtin_mico().unwrap();
    let q = robot.named("Home").unwrap();
    let mut poses = Vec::new();
    robot.tree.link_poses(&q, &mut poses);
    let touching = RobotCollider::new(&robot);
    // A link whose shape covers its frame's origin (the cube there touches it).
    let at = touching
        .links_with_shapes()
        .into_iter()
        .map(|l| poses[l])
        .rev()
        .find(|p| {
            touching
                .first_contact(&poses, &cube_below(p, 0.0), &|_, _| false)
                .is_some()
        })
        .unwrap();
    let free =
        |c: &RobotCollider, off: f64| c.first_contact(&poses, &cube_below(&at, off), &|_, _| false);
    // Bisect for the offset at which the cube, lowered from there, stops touching a link.
    let (mut lo, mut hi) = (0.0, 1.0);
    assert!(free(&touching, hi).is_none(), "a metre below is free");
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if free(&touching, mid).is_some() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let touch = hi;
    let padded = RobotCollider::new(&robot).with_clearance(0.005);
    for gap in [0.001, 0.0025, 0.004] {
        match free(&padded, touch + gap) {
            Some(Contact::Near {
                distance_m,
                clearance_m,
                obstacle,
                ..
            }) => {
                // The first link found within the clearance: not always the nearest, but within it
                // and clear of contact.
                assert!(
                    distance_m > 0.0 && distance_m <= 0.005,
                    "{distance_m} at {gap} m"
                );
                assert_eq!(clearance_m, 0.005);
                assert_eq!(obstacle, ObstacleKind::Object(3));
            }
            other => panic!("{gap} m past contact: {other:?}"),
        }
    }
    // Well past the clearance.
    assert_eq!(free(&padded, touch + 0.02), None);
    match free(&padded, touch - 0.002) {
        Some(Contact::World { obstacle, .. }) => assert_eq!(obstacle, ObstacleKind::Object(3)),
        other => panic!("2 mm inside: {other:?}"),
    }
    // The message names the distance and the clearance.
    let msg = free(&padded, touch + 0.004).unwrap().to_string();
    assert!(
        msg.contains("mm from object 3, within the 5.0 mm clearance"),
        "{msg}"
    );
    // A negative clearance is none.
    assert_eq!(
        RobotCollider::new(&robot).with_clearance(-1.0).clearance,
        0.0
    );
}
