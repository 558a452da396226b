//! Which level patches of a box are its top face: only those above the mean height of its
//! points, wherever the table stands in the frame.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::Plane;
use primgrasp_grasp::{grasps, GraspKind, Gripper};
use primgrasp_shape::classify::{Primitive, Shape};
use primgrasp_shape::fit::PlanePatch;
use primgrasp_shape::variation::PrimitiveKind;

fn level(z: f64, x: f64) -> PlanePatch {
    let p = Point3::new(x, 0.0, z);
    PlanePatch {
        plane: Plane {
            normal: Vector3::z(),
            d: -z,
        },
        centroid: p,
        inliers: Vec::new(),
    }
}

/// A 16 × 14 cm, 5 cm deep tray (or a bowl fitted as a box) on a table at height `table`: its
/// points' mean 2.8 cm up; level patches at the heights given.
fn tray(table: f64, patches: &[f64]) -> Shape {
    Shape {
        kind: PrimitiveKind::Box,
        delta: 0.0,
        table_one: PrimitiveKind::Box,
        primitive: Primitive::Box {
            centroid: Point3::new(0.5, 0.0, table + 0.028),
            center: Point3::new(0.5, 0.0, table + 0.025),
            v0: Vector3::y(),
            v1: Vector3::x(),
            extents: Vector3::new(0.14, 0.16, 0.05),
            planes: patches.iter().map(|&z| level(table + z, 0.5)).collect(),
        },
        scores: [None; 3],
        cylinder_fit: None,
    }
}

fn tops(s: &Shape) -> Vec<f64> {
    grasps(s, &Gripper::MICO)
        .into_iter()
        .filter(|g| g.kind == GraspKind::Top)
        .map(|g| g.g_p.z)
        .collect()
}

#[test]
fn a_level_patch_below_the_points_mean_is_not_a_top_face() {
    for table in [-0.1, 0.0, 0.72] {
        // The rim's level patch and the floor inside: only the rim is a top.
        let t = tops(&tray(table, &[0.045, 0.008]));
        assert_eq!(t.len(), 1, "table at {table}: {t:?}");
        assert!((t[0] - (table + 0.045)).abs() < 1e-12);
        // The floor alone gives no top grasp (it would close the fingertips on the table).
        assert!(tops(&tray(table, &[0.008])).is_empty(), "table at {table}");
        // A flat box seen from above, nearly all its points on the top: the top lies within
        // range noise of the mean and stays a top.
        assert_eq!(tops(&tray(table, &[0.0265])).len(), 1, "table at {table}");
    }
}
