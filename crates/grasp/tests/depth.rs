//! Where the fingertips close: to the widest section (the default) or by the paper's rule.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Point3, Vector3};
use primgrasp_grasp::robustness::PAD_LENGTH;
use primgrasp_grasp::{grasps, DepthRule, Grasp, Gripper, SIDE_TOP_MARGIN, TABLE_CLEARANCE};
use primgrasp_shape::classify::{Primitive, Shape};
use primgrasp_shape::fit::{Cylinder, Sphere};
use primgrasp_shape::variation::PrimitiveKind;

fn shape(kind: PrimitiveKind, primitive: Primitive) -> Shape {
    Shape {
        kind,
        delta: 0.0,
        table_one: kind,
        primitive,
        scores: [None; 3],
        cylinder_fit: None,
    }
}

/// A cylinder of radius `r`, length `h` on the table (z = 0) at (0.45, 0.1).
fn cylinder(upright: bool, r: f64, h: f64) -> Shape {
    let (axis, c) = if upright {
        (Vector3::z(), Point3::new(0.45, 0.1, h / 2.0))
    } else {
        (Vector3::new(0.6, 0.8, 0.0), Point3::new(0.45, 0.1, r))
    };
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
            protrusion: None,
        },
    )
}

fn labelled(s: &Shape, g: &Gripper, label: &str) -> Grasp {
    grasps(s, g).into_iter().find(|x| x.label == label).unwrap()
}

fn approach(x: &Grasp) -> Vector3<f64> {
    x.base_from_tool.rotation * Vector3::z()
}

fn closing(x: &Grasp) -> Vector3<f64> {
    x.base_from_tool.rotation * Vector3::x()
}

/// `x` moved `by` back along its approach (g_p stays), with the friction it needs there.
fn back(x: &Grasp, by: f64, s: &Shape, g: &Gripper) -> Grasp {
    let v = approach(x) * by;
    let mut y = x.clone();
    y.base_from_tool.translation.vector -= v;
    y.g_p_prime -= v;
    y.g1 -= v;
    y.g2 -= v;
    y.mu_required = primgrasp_grasp::robustness::mu_required(&y, s, g);
    y
}

/// A grasp taken deeper than its rule's depth (`extra` m further) must need
/// [`primgrasp_grasp::DEEPEN_GAIN`] less friction than at the rule's depth, and stay within the
/// palm's reach.
fn assert_deepened_for_less_friction(x: &Grasp, extra: f64, s: &Shape, g: &Gripper) {
    assert!(
        extra > -1e-9,
        "{}: {extra} m shallower than its rule",
        x.label
    );
    assert!(
        (x.g_p_prime - x.g_p).dot(&approach(x)) <= g.reach_at(x.width) + 1e-9,
        "{}: past the palm's reach",
        x.label
    );
    if extra > 1e-9 {
        let rule = back(x, extra, s, g);
        assert!(
            x.mu_required <= rule.mu_required - primgrasp_grasp::DEEPEN_GAIN,
            "{}: {extra} m deeper for μ {} against {}",
            x.label,
            x.mu_required,
            rule.mu_required
        );
    }
}

#[test]
fn a_lying_cylinders_top_lateral_grasp_closes_at_or_below_its_axis() {
    let g = Gripper::MICO;
    for r in [0.02, 0.033, 0.045] {
        let s = cylinder(false, r, 0.16);
        let x = labelled(&s, &g, "top-lateral");
        // Fingertips below the axis (z = r) and above the table clearance.
        assert!(
            x.g_p_prime.z <= r + 1e-9,
            "r {r}: tips at {}",
            x.g_p_prime.z
        );
        assert!(
            x.g_p_prime.z >= TABLE_CLEARANCE - 1e-9,
            "r {r}: tips at {}",
            x.g_p_prime.z
        );
        // Closing across the axis, horizontally.
        let Primitive::Cylinder { cylinder, .. } = &s.primitive else {
            unreachable!()
        };
        assert!(closing(&x).dot(&cylinder.axis).abs() < 1e-9);
        assert!(closing(&x).z.abs() < 1e-9);
    }
    // The paper's rule stops the tips min(r, 3 cm) down from the top: above the axis when r > 3 cm.
    let paper = Gripper {
        depth_rule: DepthRule::Paper,
        ..Gripper::MICO
    };
    let s = cylinder(false, 0.045, 0.16);
    let x = labelled(&s, &paper, "top-lateral");
    assert!(
        (x.g_p_prime.z - (0.09 - 0.03)).abs() < 1e-9,
        "{}",
        x.g_p_prime.z
    );
}

#[test]
fn an_upright_cans_side_grasp_closes_on_its_axis_line() {
    let g = Gripper::MICO;
    for r in [0.02, 0.033, 0.045] {
        let s = cylinder(true, r, 0.12);
        let x = labelled(&s, &g, "side");
        let a = approach(&x);
        // The axis point at the grasp's height (side grasps close above the centroid, below).
        let c = Point3::new(0.45, 0.1, x.g_p_prime.z);
        // The tips pass the axis by the gripper's margin, or as far as the palm lets them: a
        // 9 cm can meets the fingers splayed, their tips 32 mm out instead of 40, so the palm's
        // clearance stops them 17 mm past the axis. Deeper only where that needs less friction.
        let past = g.depth_margin.min(g.reach_at(2.0 * r) - r);
        let along = (c - x.g_p_prime).dot(&a);
        assert_deepened_for_less_friction(&x, -along - past, &s, &g);
        assert!(past > 0.015, "r {r}: {past}");
        // At the rule's depth the axis lies on the pads: between the fingertips and
        // PAD_LENGTH behind them,
        let rule = back(&x, -along - past, &s, &g);
        let along = (c - rule.g_p_prime).dot(&a);
        assert!(
            (-PAD_LENGTH..=0.0).contains(&along),
            "r {r}: axis {along} m along the approach"
        );
        // and on the closing plane through g'_p (no offset across the fingers), at any depth.
        let off = (c - x.g_p_prime) - a * (c - x.g_p_prime).dot(&a);
        assert!(off.dot(&(x.base_from_tool.rotation * Vector3::y())).abs() < 1e-9);
        // Pads square to the closing axis would meet the surface at θ = 0 there, so all their
        // friction would carry the weight. (The 9 cm can: its axis now lies 17 mm behind the
        // tips, between the estimate's 5 mm samples of the pads, which see θ ≈ 4°: μ 0.147
        // against m g / 2F = 0.099 at θ = 0.)
        let flat = primgrasp_grasp::robustness::flat_pad_mu(&rule, &s, &g);
        let bound = if past < g.depth_margin { 0.15 } else { 0.1 };
        assert!(flat < bound, "r {r}: {flat}");
    }
}

#[test]
fn an_upright_cans_top_grasp_reaches_half_the_finger_length_below_the_rim() {
    let g = Gripper::MICO;
    let s = cylinder(true, 0.033, 0.12);
    let x = labelled(&s, &g, "top");
    // At least half the finger length below the rim; deeper only for less friction.
    let below = 0.12 - x.g_p_prime.z;
    assert_deepened_for_less_friction(&x, below - g.finger_length / 2.0, &s, &g);
    assert!(x.g_p_prime.z >= TABLE_CLEARANCE - 1e-9, "{}", x.g_p_prime.z);
    // A short can: the tips stop TABLE_CLEARANCE above the table.
    let s = cylinder(true, 0.033, 0.04);
    let x = labelled(&s, &g, "top");
    assert!(
        (x.g_p_prime.z - TABLE_CLEARANCE).abs() < 1e-9,
        "{}",
        x.g_p_prime.z
    );
    // The paper's: min(h/2, 3 cm) below the top.
    let paper = Gripper {
        depth_rule: DepthRule::Paper,
        ..Gripper::MICO
    };
    let s = cylinder(true, 0.033, 0.12);
    let x = labelled(&s, &paper, "top");
    assert!((x.g_p_prime.z - 0.09).abs() < 1e-9, "{}", x.g_p_prime.z);
}

#[test]
fn a_spheres_grasps_close_past_its_equator_within_the_palms_reach() {
    let g = Gripper::MICO;
    let s = shape(
        PrimitiveKind::Sphere,
        Primitive::Sphere(Sphere {
            center: Point3::new(0.45, 0.0, 0.04),
            radius: 0.04,
        }),
    );
    for x in grasps(&s, &g) {
        let along = (Point3::new(0.45, 0.0, 0.04) - x.g_p_prime).dot(&approach(&x));
        assert_deepened_for_less_friction(&x, -along - g.depth_margin, &s, &g);
        assert!((x.g_p_prime - x.g_p).norm() <= g.reach() + 1e-9);
    }
}

#[test]
fn the_close_takes_the_finger_travel_plus_the_settle_time() {
    let g = Gripper::MICO;
    // Sheet §4: the tips are 59 mm apart at 0.9 rad, 50 mm at 1.0 rad.
    assert!((g.angle_at_gap(0.059) - 0.9).abs() < 1e-12);
    assert!((g.angle_at_gap(0.0545) - 0.95).abs() < 1e-12);
    assert_eq!(g.angle_at_gap(0.2), 0.0);
    assert_eq!(g.angle_at_gap(0.0), 1.3);
    // A 66 mm can at 1 rad/s: 0.82 rad, then 0.3 s of settle.
    let t = g.close_duration(0.066);
    assert!(
        (t - (0.7 + 0.2 * (0.076 - 0.066) / (0.076 - 0.059) + 0.3)).abs() < 1e-9,
        "{t}"
    );
}

#[test]
fn a_pinch_grasp_closes_the_whole_pad_on_the_wall_under_the_rim() {
    let g = Gripper::MICO;
    // A bowl 16 cm across and 6 cm deep: wider than the 12 cm opening, so a pinch, the
    // fingertips the distal pads' 30 mm flat face under the rim.
    let s = cylinder(true, 0.08, 0.06);
    let x = labelled(&s, &g, "pinch-rim");
    assert!((x.g_p.z - 0.06).abs() < 1e-9, "g_p on the rim: {}", x.g_p.z);
    assert!((x.g_p_prime.z - 0.03).abs() < 1e-9, "{}", x.g_p_prime.z);
    // A dish 3 cm deep: the fingertips stay 1 cm above its bottom.
    let dish = labelled(&cylinder(true, 0.08, 0.03), &g, "pinch-rim");
    assert!(
        (dish.g_p_prime.z - TABLE_CLEARANCE).abs() < 1e-9,
        "{}",
        dish.g_p_prime.z
    );
    // Across the wall: the closing axis is radial.
    let radial = (x.g_p - Point3::new(0.45, 0.1, 0.06)).normalize();
    assert!(closing(&x).dot(&radial).abs() > 0.999);
    // The paper's rule goes half the height down, where this bowl's wall is 3 cm further in.
    let paper = Gripper {
        depth_rule: DepthRule::Paper,
        ..Gripper::MICO
    };
    let p = labelled(&s, &paper, "pinch-rim");
    assert!((p.g_p_prime.z - 0.03).abs() < 1e-9, "{}", p.g_p_prime.z);
}

#[test]
fn the_tool_stands_back_only_as_far_as_the_splayed_fingertips_reach() {
    // MICO_KINEMATICS.md §4: the fingertips stand +2, +16, +25, +32, +39 mm along the approach
    // at 0, 0.2, 0.35, 0.5, 0.7 rad; the fingers meet a 10 cm object at about 0.38 rad.
    let g = Gripper::MICO;
    for (q, sheet) in [
        (0.0, 0.002),
        (0.2, 0.016),
        (0.35, 0.025),
        (0.5, 0.032),
        (0.7, 0.039),
    ] {
        let width = g.gap_by_angle.iter().find(|r| r[0] == q).unwrap()[1];
        let tip = g.tip_depth(width);
        assert!(
            (tip - sheet).abs() < 0.003,
            "q {q}: tips {tip} m out, sheet {sheet}"
        );
    }
    assert_eq!(g.tip_depth(0.04), g.pad_depth);
    for r in [0.02, 0.045] {
        let s = cylinder(false, r, 0.16);
        let x = labelled(&s, &g, "top-lateral");
        let back =
            (x.g_p_prime - Point3::from(x.base_from_tool.translation.vector)).dot(&approach(&x));
        assert!((back - g.tip_depth(2.0 * r)).abs() < 1e-9, "r {r}: {back}");
    }
}

/// Side grasps close above the centre of mass, as high as the fingers stay `SIDE_TOP_MARGIN`
/// under the top: the contact line must run above the centre of mass for the object to hang
/// from it. The paper's rule closes at the centroid; a short object too.
#[test]
fn side_grasps_close_above_the_centre_of_mass_with_the_fingers_on_the_wall() {
    let g = Gripper::MICO;
    let paper = Gripper {
        depth_rule: DepthRule::Paper,
        ..Gripper::MICO
    };
    for (r, h) in [(0.033, 0.10), (0.045, 0.16), (0.03, 0.20)] {
        let s = cylinder(true, r, h);
        let x = labelled(&s, &g, "side");
        // The closing line's height; the finger's upper edge is half its width above it.
        let z = x.g_p_prime.z;
        assert!(z > h / 2.0 + 0.01, "r {r}, h {h}: closes at {z}");
        assert!(
            (h - (z + g.finger_width / 2.0) - SIDE_TOP_MARGIN).abs() < 1e-9,
            "r {r}, h {h}: the finger's top edge {} under the top",
            h - (z + g.finger_width / 2.0)
        );
        // Horizontal approach and closing: only the height moved.
        assert!(approach(&x).z.abs() < 1e-9 && closing(&x).z.abs() < 1e-9);
        let p = labelled(&s, &paper, "side");
        assert!(
            (p.g_p_prime.z - h / 2.0).abs() < 1e-9,
            "paper: {}",
            p.g_p_prime.z
        );
    }
    // 4 cm tall: the finger (23 mm) and the margin leave no room above the centroid.
    let s = cylinder(true, 0.03, 0.04);
    let x = labelled(&s, &g, "side");
    assert!((x.g_p_prime.z - 0.02).abs() < 1e-9, "{}", x.g_p_prime.z);
}
/// Fingertips that close just at a can's far side (a 4 cm can, 2 cm past its axis) cross its
/// section on a tangent: the score traces the section from the first closing line that crosses
/// it by more than a graze, not from the tangent's point on the boundary, so it is finite there
/// and continuous on either side.
#[test]
fn the_score_is_finite_and_continuous_with_the_fingertips_at_a_cans_far_side() {
    let g = Gripper::MICO;
    let r = 0.02;
    let s = cylinder(true, r, 0.12);
    let x = labelled(&s, &g, "side");
    let a = approach(&x);
    let c = Point3::new(0.45, 0.1, x.g_p_prime.z);
    // Back to the tips on the far wall: 2 r past g_p.
    let deeper = (x.g_p_prime - x.g_p).dot(&a) - 2.0 * r;
    let tangent = back(&x, deeper, &s, &g);
    assert!(((c - tangent.g_p_prime).dot(&a) + r).abs() < 1e-9);
    let near = [-0.0005, 0.0005].map(|d| back(&tangent, d, &s, &g).mu_required);
    assert!(tangent.mu_required.is_finite(), "{}", tangent.mu_required);
    for m in near {
        assert!(
            (m - tangent.mu_required).abs() < 0.02,
            "μ {} at the tangent, {m} half a millimetre off",
            tangent.mu_required
        );
    }
}
