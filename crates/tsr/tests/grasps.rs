//! Grasp → TSR for every primitive and grasp kind: the nominal grasp is inside its region, and
//! poses sampled from the region keep the geometric meaning of the grasp.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use nalgebra::{Isometry3, Point3, Vector3};
use primgrasp_cloud::geom::Plane;
use primgrasp_grasp::{grasps, Grasp, GraspKind, Gripper};
use primgrasp_shape::classify::{Primitive, Protrusion, Shape};
use primgrasp_shape::fit::{Cylinder, PlanePatch, Sphere};
use primgrasp_shape::variation::PrimitiveKind;
use primgrasp_tsr::{grasp_tsr, TsrParams};
use rand::SeedableRng;

fn shape(kind: PrimitiveKind, primitive: Primitive) -> Shape {
    Shape {
        kind,
        delta: 0.0,
        table_one: kind,
        primitive,
        scores: [None, None, None],
        cylinder_fit: None,
    }
}

fn cylinder(c: Point3<f64>, axis: Vector3<f64>, r: f64, h: f64, handle: bool) -> Shape {
    let upright = axis.z.abs() > 0.9;
    shape(
        PrimitiveKind::Cylinder,
        Primitive::Cylinder {
            cylinder: Cylinder {
                point: c,
                axis,
                radius: r,
            },
            centroid: c,
            middle: c,
            height: h,
            upright,
            protrusion: handle.then(|| Protrusion {
                centroid: c + Vector3::new(0.0, 1.0, 0.0) * (r + 0.02),
                away: Vector3::new(0.0, -1.0, 0.0),
                points: 50,
            }),
        },
    )
}

fn boxy() -> Shape {
    let c = Point3::new(0.42, -0.15, 0.08);
    let patch = |n: Vector3<f64>, p: Point3<f64>| PlanePatch {
        plane: Plane {
            normal: n,
            d: -n.dot(&p.coords),
        },
        centroid: p,
        inliers: Vec::new(),
    };
    shape(
        PrimitiveKind::Box,
        Primitive::Box {
            centroid: c,
            center: c,
            v0: Vector3::y(),
            v1: Vector3::x(),
            extents: Vector3::new(0.06, 0.10, 0.16),
            planes: vec![
                patch(Vector3::z(), c + Vector3::z() * 0.08),
                patch(-Vector3::x(), c - Vector3::x() * 0.05),
            ],
        },
    )
}

fn fingertips(t: &Isometry3<f64>, g: &Gripper) -> Point3<f64> {
    Point3::from(t.translation.vector + t.rotation * Vector3::z() * g.pad_depth)
}

fn approach(t: &Isometry3<f64>) -> Vector3<f64> {
    t.rotation * Vector3::z()
}

fn check_region(s: &Shape, g: &Grasp, p: &TsrParams, seed: u64) -> Vec<Isometry3<f64>> {
    let tsr = grasp_tsr(g, s, p).expect("tsr");
    let d = (tsr.nominal().to_homogeneous() - g.base_from_tool.to_homogeneous())
        .abs()
        .max();
    assert!(d < 1e-9, "{}: nominal is the grasp", g.label);
    assert!(tsr.contains(&g.base_from_tool, 1e-9), "{}", g.label);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    (0..300)
        .map(|_| {
            let t = tsr.sample(&mut rng);
            assert!(
                tsr.contains(&t, 1e-9) && tsr.distance(&t) < 1e-7,
                "{}",
                g.label
            );
            t
        })
        .collect()
}

const G: Gripper = Gripper::MICO;

#[test]
fn sphere_grasps_rotate_about_the_centre() {
    let p = TsrParams::default();
    let c = Point3::new(0.45, 0.12, 0.04);
    let s = shape(
        PrimitiveKind::Sphere,
        Primitive::Sphere(Sphere {
            center: c,
            radius: 0.04,
        }),
    );
    let gs = grasps(&s, &G);
    assert!(
        gs.iter().any(|g| g.kind == GraspKind::Top) && gs.iter().any(|g| g.kind == GraspKind::Side)
    );
    for g in &gs {
        let r0 = (fingertips(&g.base_from_tool, &G) - c).norm();
        let mut max_tilt: f64 = 0.0;
        for t in check_region(&s, g, &p, 1) {
            // The approach line passes through the centre, up to the depth tolerance, which
            // Bw applies along the region frame's (nominal) z before the rotation.
            let o = Point3::from(t.translation.vector);
            let a = approach(&t);
            let off = (c - o) - a * (c - o).dot(&a);
            let tilt = a.angle(&approach(&g.base_from_tool));
            assert!(
                off.norm() <= p.depth * tilt.sin() + 1e-9,
                "{}: approach misses the centre by {}",
                g.label,
                off.norm()
            );
            // The fingertips stay at the grasp's depth ± the depth tolerance.
            let r = (fingertips(&t, &G) - c).norm();
            assert!((r - r0).abs() <= p.depth + 1e-9);
            max_tilt = max_tilt.max(a.angle(&approach(&g.base_from_tool)));
        }
        assert!(max_tilt <= p.sphere_tilt * 2f64.sqrt() + 1e-9);
        assert!(
            max_tilt > p.sphere_tilt * 0.5,
            "the region is not degenerate"
        );
    }
}

#[test]
fn upright_cylinder_top_is_free_about_the_axis_and_side_slides_along_it() {
    let p = TsrParams::default();
    let c = Point3::new(0.45, 0.0, 0.06);
    for handle in [false, true] {
        let s = cylinder(c, Vector3::z(), 0.033, 0.12, handle);
        let gs = grasps(&s, &G);
        let top = gs.iter().find(|g| g.label == "top").expect("top");
        let side_label = if handle {
            "side-opposite-handle"
        } else {
            "side"
        };
        let side = gs.iter().find(|g| g.label == side_label).expect(side_label);
        // Top: the closing axis turns all the way round the axis; the approach stays near −z.
        let mut angles = Vec::new();
        for t in check_region(&s, top, &p, 2) {
            assert!(approach(&t).angle(&-Vector3::z()) <= p.tilt * 2f64.sqrt() + 1e-9);
            let x = t.rotation * Vector3::x();
            angles.push(x.y.atan2(x.x));
            let f = fingertips(&t, &G);
            let radial = ((f.x - c.x).powi(2) + (f.y - c.y).powi(2)).sqrt();
            // Lateral slack plus the tilt's swing of the fingertips (pad depth + depth tolerance).
            assert!(
                radial
                    <= p.lateral * 2f64.sqrt()
                        + (G.pad_depth + p.depth) * (p.tilt * 2f64.sqrt()).sin()
                        + 1e-6
            );
        }
        angles.sort_by(f64::total_cmp);
        let widest_gap = angles.windows(2).map(|w| w[1] - w[0]).fold(
            angles[0] + std::f64::consts::TAU - angles[angles.len() - 1],
            f64::max,
        );
        assert!(
            widest_gap < 0.3,
            "yaw about the axis is free (largest gap {widest_gap:.2} rad)"
        );
        // Side: the fingertips slide along the axis and turn about it, at a fixed depth.
        let f0 = fingertips(&side.base_from_tool, &G);
        let around = if handle { p.around_handle } else { p.around };
        let mut max_turn: f64 = 0.0;
        let mut heights = Vec::new();
        for t in check_region(&s, side, &p, 3) {
            let f = fingertips(&t, &G);
            heights.push(f.z);
            let radial = ((f.x - c.x).powi(2) + (f.y - c.y).powi(2)).sqrt();
            let r0 = ((f0.x - c.x).powi(2) + (f0.y - c.y).powi(2)).sqrt();
            assert!(
                (radial - r0).abs() <= p.depth + p.lateral + 0.004,
                "{side_label}: {radial} vs {r0}"
            );
            let a = approach(&t);
            let a0 = approach(&side.base_from_tool);
            let turn = (a.y.atan2(a.x) - a0.y.atan2(a0.x) + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            max_turn = max_turn.max(turn.abs());
            // The fingers stay on the visible length.
            assert!(f.z - G.pad_depth * 0.0 >= c.z - 0.06 - 1e-3 && f.z <= c.z + 0.06 + 1e-3);
        }
        assert!(
            max_turn <= around + p.tilt + 1e-6 && max_turn > around * 0.5,
            "{side_label}: turn {max_turn}"
        );
        let span = heights.iter().cloned().fold(f64::MIN, f64::max)
            - heights.iter().cloned().fold(f64::MAX, f64::min);
        assert!(
            span > p.slide,
            "{side_label}: slides {span:.3} m along the axis"
        );
    }
}

#[test]
fn lying_cylinder_top_lateral_slides_along_the_axis() {
    let p = TsrParams::default();
    let c = Point3::new(0.45, 0.0, 0.033);
    let s = cylinder(c, Vector3::y(), 0.033, 0.15, false);
    let gs = grasps(&s, &G);
    let g = gs
        .iter()
        .find(|g| g.label == "top-lateral")
        .expect("top-lateral");
    let mut ys = Vec::new();
    for t in check_region(&s, g, &p, 4) {
        let f = fingertips(&t, &G);
        ys.push(f.y);
        // Closing stays across the axis.
        let x = t.rotation * Vector3::x();
        assert!(x.dot(&Vector3::y()).abs() < (p.tilt * 2.0).sin() + 1e-6);
    }
    let span =
        ys.iter().cloned().fold(f64::MIN, f64::max) - ys.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 0.03, "slides {span:.3} m along the axis");
}

#[test]
fn wide_cylinder_pinch_moves_along_the_rim() {
    let p = TsrParams::default();
    let c = Point3::new(0.45, 0.0, 0.04);
    let s = cylinder(c, Vector3::z(), 0.08, 0.08, false);
    let gs = grasps(&s, &G);
    let g = gs
        .iter()
        .find(|g| g.kind == GraspKind::Pinch)
        .expect("pinch");
    let mut turn: f64 = 0.0;
    let f0 = fingertips(&g.base_from_tool, &G);
    for t in check_region(&s, g, &p, 5) {
        let f = fingertips(&t, &G);
        let radial = ((f.x - c.x).powi(2) + (f.y - c.y).powi(2)).sqrt();
        assert!((radial - 0.08).abs() < 0.012, "on the rim: {radial}");
        let a = (f.y - c.y).atan2(f.x - c.x) - (f0.y - c.y).atan2(f0.x - c.x);
        let a = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        turn = turn.max(a.abs());
    }
    assert!(
        turn > p.rim * 0.6 && turn < p.rim * 1.3,
        "along the rim by {turn:.2} rad"
    );
}

#[test]
fn box_grasps_stay_on_their_face() {
    let p = TsrParams::default();
    let s = boxy();
    let gs = grasps(&s, &G);
    assert!(
        gs.iter().any(|g| g.kind == GraspKind::Top) && gs.iter().any(|g| g.kind == GraspKind::Side)
    );
    for g in &gs {
        let f0 = fingertips(&g.base_from_tool, &G);
        let x0 = g.base_from_tool.rotation * Vector3::x();
        for t in check_region(&s, g, &p, 6) {
            let f = fingertips(&t, &G);
            // Along the closing axis the fingertips stay centred on the box.
            assert!(
                (f - f0).dot(&x0).abs()
                    <= p.lateral + (G.pad_depth + p.depth) * p.tilt.sin() * 2.0 + 1e-6
            );
            assert!(
                approach(&t).angle(&approach(&g.base_from_tool))
                    <= p.tilt * 2f64.sqrt() + p.box_yaw * 0.0 + 1e-6
            );
            // A side grasp closes above the middle (the fingers 1 cm under the 16 cm top) and
            // slides only as far as the fingers stay on the face: up to the top, down by at
            // most `slide`.
            if g.kind == GraspKind::Side {
                let q = t * (g.base_from_tool.inverse() * g.g_p_prime);
                assert!(
                    q.z + G.finger_width / 2.0 <= 0.16 + 1e-9,
                    "the fingers' top edge at {:.4} m",
                    q.z + G.finger_width / 2.0
                );
                assert!(q.z >= g.g_p_prime.z - p.slide - 1e-9, "{}", q.z);
            }
        }
    }
    let side = gs.iter().find(|g| g.kind == GraspKind::Side).unwrap();
    assert!((side.g_p_prime.z - (0.16 - G.finger_width / 2.0 - 0.01)).abs() < 1e-9);
}

/// A 6 × 9 cm box `h` tall on the table at z = 0, its top face seen.
fn box_on_table(h: f64) -> Shape {
    let c = Point3::new(0.45, 0.0, h / 2.0);
    let top = c + Vector3::z() * (h / 2.0);
    shape(
        PrimitiveKind::Box,
        Primitive::Box {
            centroid: c,
            center: c,
            v0: Vector3::x(),
            v1: Vector3::y(),
            extents: Vector3::new(0.06, 0.09, h),
            planes: vec![PlanePatch {
                plane: Plane {
                    normal: Vector3::z(),
                    d: -top.z,
                },
                centroid: top,
                inliers: Vec::new(),
            }],
        },
    )
}

#[test]
fn a_box_top_grasp_keeps_both_fingertips_past_the_top_edge() {
    let p = TsrParams::default();
    // A 3.5 cm soap box (its top grasp closes at mid-face, 1.75 cm down: less than the 2 cm
    // overlap, so the region may not back off or tilt the closing axis), a 6 cm box and a
    // 16 cm one (room for the whole depth tolerance and tilt).
    for (h, full) in [
        (0.035, false),
        (0.04, false),
        (0.045, false),
        (0.06, false),
        (0.16, true),
    ] {
        let s = box_on_table(h);
        let g = grasps(&s, &G)
            .into_iter()
            .find(|g| g.kind == GraspKind::Top)
            .expect("a top grasp");
        let depth = h - g.g_p_prime.z;
        let keep = depth.min(p.pad_overlap);
        let tsr = grasp_tsr(&g, &s, &p).expect("tsr");
        if full {
            assert_eq!(tsr.bounds[2][0], -p.depth, "{h}");
            assert_eq!(tsr.bounds[4][1], p.tilt, "{h}");
        }
        if depth <= p.pad_overlap {
            assert_eq!(tsr.bounds[2][0], 0.0, "{h}: no backing off");
            assert_eq!(tsr.bounds[4][1], 0.0, "{h}: no tilt of the closing axis");
        }
        let x = g.base_from_tool.rotation * Vector3::x();
        let tips = [
            g.g_p_prime + x * (g.width / 2.0),
            g.g_p_prime - x * (g.width / 2.0),
        ];
        let mut highest = f64::NEG_INFINITY;
        for t in check_region(&s, &g, &p, 11) {
            let moved = t * g.base_from_tool.inverse();
            for tip in &tips {
                let z = (moved * tip).z;
                highest = highest.max(z);
                assert!(
                    z <= h - keep + 1e-9,
                    "{h}: a fingertip {:.1} mm below the top, less than {:.1}",
                    (h - z) * 1e3,
                    keep * 1e3
                );
            }
        }
        // The bound is reached, not just respected: where it cuts the back-off short, the
        // region's highest fingertip comes within 3 mm of it.
        if depth > p.pad_overlap && tsr.bounds[2][0] > -p.depth {
            assert!(highest > h - keep - 0.003, "{h}: highest {highest}");
        }
    }
}
