//! A box seen square to its broad face (no end face among its planes) still gets the side grasp
//! on the end toward the robot, across its thin side; one whose end face was seen keeps the
//! paper's grasp on it alone.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::Plane;
use primgrasp_grasp::robustness::{self, finger_contacts, torsion_lever};
use primgrasp_grasp::{grasps, DepthRule, GraspKind, Gripper};
use primgrasp_shape::classify::{Primitive, Shape};
use primgrasp_shape::fit::PlanePatch;
use primgrasp_shape::variation::PrimitiveKind;

fn patch(normal: Vector3<f64>, centroid: Point3<f64>) -> PlanePatch {
    PlanePatch {
        plane: Plane {
            normal,
            d: -normal.dot(&centroid.coords),
        },
        centroid,
        inliers: Vec::new(),
    }
}

/// A 5 × 10 × 19 cm bottle-like box standing at (0.45, 0.1), yawed `yaw` (its thin axis v0
/// along (cos yaw, sin yaw)), with the planes given as (normal, centroid).
fn bottle(yaw: f64, planes: Vec<PlanePatch>) -> Shape {
    let v0 = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let v1 = Vector3::z().cross(&v0);
    let center = Point3::new(0.45, 0.1, 0.095);
    Shape {
        kind: PrimitiveKind::Box,
        delta: 0.6,
        table_one: PrimitiveKind::Box,
        primitive: Primitive::Box {
            centroid: center - v0 * 0.02,
            center,
            v0,
            v1,
            extents: Vector3::new(0.05, 0.10, 0.19),
            planes,
        },
        scores: [None; 3],
        cylinder_fit: None,
    }
}

#[test]
fn a_box_whose_end_faces_were_not_seen_is_grasped_on_the_end_toward_the_robot() {
    for yaw in [0.0f64, 0.5, -0.7, 1.2, 3.0] {
        let v0 = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let v1 = Vector3::z().cross(&v0);
        let center = Point3::new(0.45, 0.1, 0.095);
        // Only the broad face toward the camera was peeled (its normal along v0).
        let s = bottle(yaw, vec![patch(-v0, center - v0 * 0.025)]);
        let side: Vec<_> = grasps(&s, &Gripper::MICO)
            .into_iter()
            .filter(|g| g.kind == GraspKind::Side)
            .collect();
        assert_eq!(side.len(), 1, "yaw {yaw}");
        let g = &side[0];
        let rot = g.base_from_tool.rotation;
        let (x, z) = (rot * Vector3::x(), rot * Vector3::z());
        // It approaches along v1, from the end nearer the robot's base (at the origin).
        assert!(z.cross(&v1).norm() < 1e-9, "yaw {yaw}: approach {z}");
        let end = center - z * 0.05;
        assert!(
            end.coords.xy().norm() < (center + z * 0.05).coords.xy().norm(),
            "yaw {yaw}: approaches from the far end"
        );
        // It closes across the thin side. The widest rule puts the fingertips on the box's
        // middle (mid-face), the end face 5 cm before them; deepening may take them further
        // along the approach, within the palm's reach, when that needs less friction.
        assert!(x.cross(&v0).norm() < 1e-9, "yaw {yaw}: closing {x}");
        assert!((g.g_p - end).norm() < 1e-9, "yaw {yaw}: g_p {}", g.g_p);
        let past = (g.g_p_prime - center).dot(&z);
        assert!(
            (g.g_p_prime - center - z * past).norm() < 1e-9 && past > -1e-9,
            "yaw {yaw}: g'_p {}",
            g.g_p_prime
        );
        assert!(
            (g.g_p_prime - g.g_p).norm() <= Gripper::MICO.reach_at(0.05) + 1e-9,
            "yaw {yaw}: {past} past the middle"
        );
        assert!((g.width - 0.05).abs() < 1e-12);
        let mut mid = g.clone();
        mid.base_from_tool.translation.vector -= z * past;
        mid.g_p_prime -= z * past;
        mid.g1 -= z * past;
        mid.g2 -= z * past;
        let at_mid = robustness::mu_required(&mid, &s, &Gripper::MICO);
        assert!(
            past < 1e-9 || g.mu_required <= at_mid - primgrasp_grasp::DEEPEN_GAIN,
            "yaw {yaw}: {past} deeper for μ {} against {at_mid}",
            g.mu_required
        );
        // The pads close square on the broad faces but touch only their first 28 mm past the
        // end (the MICO's faces splay beyond), so the box's middle lies ahead of the line
        // through the pads' middles, level with it: the weight's moment about that line is the
        // pads' torsion to carry (robustness::contact_mu), on top of the weight's friction
        // m g / 2N on parallel faces. At the middle the first touch alone needs μ 0.43; pressed
        // in, the other phalanx bears on the face too (robustness::PAD_PRESS), which can only
        // ease it (0.40); taken 2 cm deeper, the pads' middles come nearer the box's middle and
        // it holds at μ 0.3.
        assert!(
            (0.35..0.44).contains(&at_mid),
            "yaw {yaw}: μ {at_mid} at the middle"
        );
        assert!(
            past > 0.0 && g.mu_required < 0.3,
            "yaw {yaw}: {past} past the middle, μ {}",
            g.mu_required
        );
        let c = finger_contacts(g, &s, &Gripper::MICO).unwrap();
        let weight = robustness::DENSITY * 0.05 * 0.10 * 0.19 * robustness::G;
        let n = c[0].force.min(c[1].force);
        let lever = (center - c[0].middle).dot(&z);
        let below = c[0].middle.z - center.z;
        assert!(
            lever > 0.0 && below.abs() < 1e-9,
            "yaw {yaw}: {lever} {below}"
        );
        let moment = weight * lever * robustness::SETTLE_TILT_DEG.to_radians().cos();
        let length = (c[0].length + c[1].length) / 2.0;
        let rho = torsion_lever(Gripper::MICO.finger_width, length);
        let want = (weight / (2.0 * n)).hypot(moment / (2.0 * n * rho));
        assert!(
            (g.mu_required - want).abs() < 0.01 * want && g.mu_required < 0.6,
            "yaw {yaw}: μ {} vs {want}",
            g.mu_required
        );
    }
}

#[test]
fn a_seen_end_face_keeps_its_own_side_grasp_and_the_papers_rule_adds_none() {
    let v0 = Vector3::x();
    let v1 = Vector3::y();
    let center = Point3::new(0.45, 0.1, 0.095);
    let broad = patch(-v0, center - v0 * 0.025);
    let end = patch(-v1, center - v1 * 0.05);
    let s = bottle(0.0, vec![broad.clone(), end]);
    let side: Vec<_> = grasps(&s, &Gripper::MICO)
        .into_iter()
        .filter(|g| g.kind == GraspKind::Side)
        .collect();
    assert_eq!(side.len(), 1);
    let z = side[0].base_from_tool.rotation * Vector3::z();
    assert!((z - v1).norm() < 1e-9, "into the seen end face: {z}");
    let paper = Gripper {
        depth_rule: DepthRule::Paper,
        ..Gripper::MICO
    };
    let s = bottle(0.0, vec![broad]);
    assert!(grasps(&s, &paper).iter().all(|g| g.kind != GraspKind::Side));
}
