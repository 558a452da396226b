//! The gripper model the grasps are scored with (`robot.toml [gripper]`) against the finger
//! hulls the simulator closes: the inner face traced by ray casts must match the configured
//! polyline, and turn with the finger joint as the model turns it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Point3, Vector3};
use parry3d_f64::query::Ray;
use parry3d_f64::shape::SharedShape;
use primgrasp_grasp::Gripper;
use primgrasp_robot::Robot;
use primgrasp_sim::{fingers, link_poses, LinkHulls};
use primgrasp_world::convert::{point_to_parry, pose_to_parry, vec_to_parry};

/// The +x finger's inner face at finger angle `q`: for each z (tool frame), the x where a ray
/// from the closing plane's centre line along +x first meets the finger's hulls.
fn traced(q: f64, zs: &[f64]) -> Vec<Option<f64>> {
    traced_links(q, zs, None)
}

/// [`traced`] against one phalanx's hull alone (0: proximal, 1: distal), or both.
fn traced_links(q: f64, zs: &[f64], phalanx: Option<usize>) -> Vec<Option<f64>> {
    let robot = Robot::builtin_mico().unwrap();
    let hulls = LinkHulls::load(&robot).unwrap();
    let (roots, owner) = fingers(&robot);
    let tip = robot.tree.index(robot.tip_link()).unwrap();
    let home = robot.named("Home").unwrap();
    let poses = link_poses(&robot, &home, &[q, q]);
    let shapes: Vec<(usize, SharedShape)> = hulls
        .by_link
        .iter()
        .filter(|(l, _)| owner[**l] == Some(0))
        // The proximal phalanx is the finger's root link, the distal one the other.
        .filter(|(l, _)| phalanx.is_none_or(|k| (**l == roots[0]) == (k == 0)))
        .map(|(l, v)| {
            let pts: Vec<_> = v.iter().map(point_to_parry).collect();
            (*l, SharedShape::convex_hull(&pts).unwrap())
        })
        .collect();
    let ee = poses[tip];
    zs.iter()
        .map(|&z| {
            let ray = Ray::new(
                point_to_parry(&(ee * Point3::new(0.0, 0.0, z))),
                vec_to_parry(&(ee * Vector3::x())),
            );
            shapes
                .iter()
                .filter_map(|(l, s)| s.cast_ray(&pose_to_parry(&poses[*l]), &ray, 1.0, true))
                .reduce(f64::min)
        })
        .collect()
}

/// The model's face at angle `q`: the configured polyline turned about the knuckle, its x at `z`.
fn model(g: &Gripper, q: f64, z: f64) -> Option<f64> {
    polyline(g, &g.inner_face, q, z)
}

/// A polyline given at `inner_face_angle` (the face, or one phalanx's), turned to `q`: its x
/// at `z`.
fn polyline(g: &Gripper, face: &[[f64; 2]], q: f64, z: f64) -> Option<f64> {
    let (s, c) = (q - g.inner_face_angle).sin_cos();
    let [kx, kz] = g.knuckle;
    let pts: Vec<[f64; 2]> = face
        .iter()
        .map(|&[px, pz]| {
            let (rx, rz) = (px - kx, pz - kz);
            [kx + rx * c - rz * s, kz + rx * s + rz * c]
        })
        .collect();
    pts.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        ((a[1] - z) * (b[1] - z) <= 0.0 && a[1] != b[1])
            .then(|| a[0] + (b[0] - a[0]) * (z - a[1]) / (b[1] - a[1]))
    })
}

#[test]
fn the_configured_inner_face_matches_the_finger_hulls_at_every_closing_angle() {
    let g = Gripper::MICO;
    for q in [0.5, 0.7, 0.9, 1.1] {
        // From just ahead of the knuckle to 5 mm short of the fingertip at this angle.
        let zs: Vec<f64> = (0..=13).map(|k| -0.03 + 0.005 * k as f64).collect();
        let hull = traced(q, &zs);
        let mut compared = 0;
        for (z, h) in zs.iter().zip(&hull) {
            let (Some(h), Some(m)) = (h, model(&g, q, *z)) else {
                continue;
            };
            compared += 1;
            assert!(
                (h - m).abs() < 1.5e-3,
                "q {q}: at z = {z:.3} the hull's face is at x = {h:.4}, the model's at {m:.4}"
            );
        }
        assert!(compared >= 8, "q {q}: only {compared} heights compared");
    }
}

/// Each phalanx's own face (`phalanges`), which the score's second contact is searched on,
/// matches that phalanx's hull alone, where the two overlap at the distal joint too.
#[test]
fn each_phalanx_face_matches_its_own_hull() {
    let g = Gripper::MICO;
    for q in [0.5, 0.7, 0.9, 1.1] {
        for (k, face) in g.phalanges.iter().enumerate() {
            let zs: Vec<f64> = (0..=100).map(|i| -0.06 + 0.001 * i as f64).collect();
            let hull = traced_links(q, &zs, Some(k));
            let mut compared = 0;
            for (z, h) in zs.iter().zip(&hull) {
                let (Some(h), Some(m)) = (h, polyline(&g, face, q, *z)) else {
                    continue;
                };
                compared += 1;
                // The second contact's gap is a millimetre or two: the faces must be finer.
                assert!(
                    (h - m).abs() < 5e-4,
                    "q {q}, phalanx {k}: at z = {z:.3} the hull's face is at x = {h:.4}, the model's at {m:.4}"
                );
            }
            assert!(
                compared >= 8,
                "q {q}, phalanx {k}: only {compared} heights compared"
            );
        }
    }
}

#[test]
fn the_faces_splay_out_below_one_radian_and_close_in_above() {
    // The slope of the traced face between z = −20 mm and +30 mm: outward (x grows toward the
    // fingertips) when the hand is open wider than about 5 cm.
    let slope = |q: f64| {
        let t = traced(q, &[-0.02, 0.03]);
        (t[1].unwrap() - t[0].unwrap()) / 0.05
    };
    assert!(slope(0.5) > 0.4, "{}", slope(0.5));
    assert!(slope(0.8) > 0.2, "{}", slope(0.8));
    assert!(slope(1.2) < 0.0, "{}", slope(1.2));
}

/// The grasp score lets a held object settle as far about its contact line as the simulator's
/// judge lets it tip (`robustness::SETTLE_TILT_DEG`): the two must stay one figure.
#[test]
fn the_scores_settle_tilt_is_the_judges_tipped_threshold() {
    assert_eq!(
        primgrasp_grasp::robustness::SETTLE_TILT_DEG,
        primgrasp_sim::judge::TIPPED_DEG
    );
}
