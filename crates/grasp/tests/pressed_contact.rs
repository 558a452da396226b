//! A finger pressed on a wide box's top edge bears on its side too: the simulator's fingers,
//! 1.5 cm past the widest rule on a 9 cm box, press the top edge with the proximal phalanx
//! (normal tilted 26°) and the box's side, 1-2 mm under the edge, with the upper end of the
//! distal phalanx (normal level), and hold it (37.5 N a finger); at the rule's depth the distal
//! pad alone meets the edge (27°, 17.5 N) and the box slips out. The score sees both.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::Plane;
use primgrasp_grasp::robustness::{finger_contacts, mu_required};
use primgrasp_grasp::{grasps, Grasp, GraspKind, Gripper};
use primgrasp_shape::classify::{Primitive, Shape};
use primgrasp_shape::fit::PlanePatch;
use primgrasp_shape::variation::PrimitiveKind;

/// The eval set's Chocolate box, 13 × 9 × 5 cm, lying on a table at z = 0.
fn chocolate_box() -> Shape {
    let top = Point3::new(0.5, 0.0, 0.05);
    Shape {
        kind: PrimitiveKind::Box,
        delta: 0.0,
        table_one: PrimitiveKind::Box,
        primitive: Primitive::Box {
            centroid: Point3::new(0.5, 0.0, 0.03),
            center: Point3::new(0.5, 0.0, 0.025),
            v0: Vector3::y(),
            v1: Vector3::x(),
            extents: Vector3::new(0.09, 0.13, 0.05),
            planes: vec![PlanePatch {
                plane: Plane {
                    normal: Vector3::z(),
                    d: -0.05,
                },
                centroid: top,
                inliers: Vec::new(),
            }],
        },
        scores: [None; 3],
        cylinder_fit: None,
    }
}

/// `x` with its fingertips `depth` past g_p along the approach.
fn at_depth(x: &Grasp, depth: f64) -> Grasp {
    let a = x.base_from_tool.rotation * Vector3::z();
    let by = depth - (x.g_p_prime - x.g_p).dot(&a);
    let mut y = x.clone();
    y.base_from_tool.translation.vector += a * by;
    y.g_p_prime += a * by;
    y.g1 += a * by;
    y.g2 += a * by;
    y
}

/// The contact normals' tilt toward the fingertips, degrees (both fingers).
fn tilts(x: &Grasp, s: &Shape) -> [f64; 2] {
    let c = finger_contacts(x, s, &Gripper::MICO).unwrap();
    c.map(|k| k.tilt.to_degrees())
}

#[test]
fn a_pressed_finger_also_bears_on_a_wide_boxs_side_below_its_top_edge() {
    let s = chocolate_box();
    let g = Gripper::MICO;
    let top = grasps(&s, &g)
        .into_iter()
        .find(|x| x.kind == GraspKind::Top)
        .unwrap();
    // The widest rule: half the 5 cm height. There the distal pad alone meets the edge.
    let rule = at_depth(&top, 0.025);
    let deep = at_depth(&top, 0.04);
    let (t_rule, t_deep) = (tilts(&rule, &s), tilts(&deep, &s));
    let (m_rule, m_deep) = (mu_required(&rule, &s, &g), mu_required(&deep, &s, &g));
    // At the rule's depth one contact a finger, tilted as the simulator's (27°) within 5°.
    for t in t_rule {
        assert!((20.0..32.0).contains(&t), "rule: tilt {t:.1}°");
    }
    assert!(m_rule > 0.5, "rule: μ {m_rule:.3}");
    // 1.5 cm deeper the distal phalanx's upper end presses the side too: the resultant turns
    // toward level (a single touch there tilts more than at the rule, 27°: the splay grows),
    // and the box needs less friction.
    for (d, r) in t_deep.iter().zip(&t_rule) {
        assert!(
            *d < r - 2.0,
            "deeper: tilt {d:.1}° against {r:.1}° at the rule"
        );
    }
    assert!(
        m_deep < m_rule - 0.05,
        "deeper: μ {m_deep:.3} against {m_rule:.3}"
    );
    // So the grasp goes that deep (the table's bound: 1 cm above the box's bottom).
    let chosen = (top.g_p_prime - top.g_p).norm();
    assert!((chosen - 0.04).abs() < 1e-9, "chosen depth {chosen:.4}");
    assert!((top.mu_required - m_deep).abs() < 1e-12);
}
