//! Grasps for shape primitives (Jain & Argall 2016, §IV-B, Tables II–IV).
//!
//! Each grasp is a pose of the gripper's tool frame in the robot base frame (z = approach, out
//! of the palm toward the fingertips; x = closing axis, as the MICO's `end_effector` frame),
//! with the paper's points g_p (on the primitive's surface, from the table), g'_p (the finger
//! offset: where the fingertips close) and g1, g2 = g'_p ± Ω/2 along the closing axis.
//!
//! Readings of the paper (where it leaves a choice):
//! - ŷ, "toward the robot", is the horizontal unit vector from the object toward the base
//!   axis (the paper's ŷ for an object straight ahead, our −x there); x̂ = ŷ × ẑ is its
//!   left–right axis, so (x̂, ŷ, ẑ) is right-handed.
//! - The approach runs from g_p into the object: −ŷ for side grasps, −ẑ for top and pinch
//!   grasps, −ĉ_pr opposite a handle, −n into a box face.
//! - g'_p = g_p + approach · min(half the object's depth along the approach, `max_depth`).
//! - The tool frame's origin is `pad_depth` behind g'_p along the approach, so the fingertips
//!   close at g'_p.
//! - ĉ_pr points from the protrusion toward the axis (horizontal), so Table III's
//!   g_p = c_c + c_r·ĉ_pr is on the side opposite the handle, and ĉ⊥pr = ĉ_pr × ĉ_a.
//! - For boxes, v1 is the major and v0 the minor principal axis of the points' horizontal
//!   spread: side grasps go on faces whose normal is along v1, top grasps on faces along ẑ,
//!   and both close along v0, across the box's thin side.
#![deny(missing_docs)]

pub mod intent;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use primgrasp_shape::classify::{Primitive, Shape};
use serde::Deserialize;

/// A two-finger parallel gripper.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gripper {
    /// Ω: the fingertip opening at full open, m (MICO: ≈ 0.12, MICO_KINEMATICS.md §4).
    pub opening: f64,
    /// Knuckle to fingertip, m (MICO: ≈ 0.088).
    pub finger_length: f64,
    /// From the tool frame's origin back to the finger knuckles (the palm), m (MICO ≈ 0.045).
    pub palm_depth: f64,
    /// From the tool frame's origin to where the fingertips close, along the approach, m.
    pub pad_depth: f64,
    /// Deepest g'_p goes past g_p into the object, m.
    pub max_depth: f64,
}

impl Gripper {
    /// The MICO 2-finger hand's model-derived figures (MICO_KINEMATICS.md §4).
    pub const MICO: Gripper = Gripper {
        opening: 0.12,
        finger_length: 0.088,
        palm_depth: 0.045,
        pad_depth: 0.04,
        max_depth: 0.03,
    };
}

/// The paper's grasp kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspKind {
    /// From above.
    Top,
    /// From the side.
    Side,
    /// On the rim, for cylinders wider than the gripper.
    Pinch,
}

impl GraspKind {
    /// Lower-case name, as in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Top => "top",
            Self::Side => "side",
            Self::Pinch => "pinch",
        }
    }
}

/// One grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    /// Top, side or pinch.
    pub kind: GraspKind,
    /// Semantic label: `top`, `side`, `top-lateral`, `side-opposite-handle`, `pinch-rim`.
    pub label: &'static str,
    /// The tool frame in the base frame.
    pub base_from_tool: Isometry3<f64>,
    /// g_p.
    pub g_p: Point3<f64>,
    /// g'_p.
    pub g_p_prime: Point3<f64>,
    /// g1.
    pub g1: Point3<f64>,
    /// g2.
    pub g2: Point3<f64>,
}

/// The horizontal unit vector from `c` toward the base's z axis (−x for a point on the axis).
pub fn toward_robot(c: &Point3<f64>) -> Vector3<f64> {
    let v = Vector3::new(-c.x, -c.y, 0.0);
    if v.norm() < 1e-6 {
        -Vector3::x()
    } else {
        v.normalize()
    }
}

fn make(
    kind: GraspKind,
    label: &'static str,
    g_p: Point3<f64>,
    approach: Vector3<f64>,
    closing: Vector3<f64>,
    depth: f64,
    g: &Gripper,
) -> Option<Grasp> {
    let z = approach.try_normalize(1e-9)?;
    let x = (closing - z * closing.dot(&z)).try_normalize(1e-6)?;
    let y = z.cross(&x);
    let g_p_prime = g_p + z * depth.clamp(0.0, g.max_depth);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let origin = g_p_prime - z * g.pad_depth;
    let pose = Isometry3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    );
    let half = x * (g.opening / 2.0);
    Some(Grasp {
        kind,
        label,
        base_from_tool: pose,
        g_p,
        g_p_prime,
        g1: g_p_prime + half,
        g2: g_p_prime - half,
    })
}

/// The grasps of one analysed object (Tables II–IV).
pub fn grasps(shape: &Shape, g: &Gripper) -> Vec<Grasp> {
    let z = Vector3::z();
    let mut out = Vec::new();
    match &shape.primitive {
        Primitive::Sphere(s) => {
            let y = toward_robot(&s.center);
            let x = y.cross(&z);
            out.extend(make(
                GraspKind::Side,
                "side",
                s.center + y * s.radius,
                -y,
                x,
                s.radius,
                g,
            ));
            out.extend(make(
                GraspKind::Top,
                "top",
                s.center + z * s.radius,
                -z,
                x,
                s.radius,
                g,
            ));
        }
        Primitive::Cylinder {
            cylinder,
            centroid,
            height,
            upright,
            protrusion,
        } => {
            let (c, r, h) = (centroid, cylinder.radius, *height);
            let y = toward_robot(c);
            let x = y.cross(&z);
            if r > g.opening / 2.0 {
                // Too wide to span: pinch the rim nearest the robot, closing across the wall.
                out.extend(make(
                    GraspKind::Pinch,
                    "pinch-rim",
                    c + y * r + z * (h / 2.0),
                    -z,
                    y,
                    h / 2.0,
                    g,
                ));
            } else if !upright {
                let perp = cylinder.axis.cross(&z).try_normalize(1e-9).unwrap_or(x);
                out.extend(make(
                    GraspKind::Top,
                    "top-lateral",
                    c + z * r,
                    -z,
                    perp,
                    r,
                    g,
                ));
            } else {
                match protrusion {
                    Some(p) => {
                        let cpr = p.away;
                        let perp = cpr.cross(&cylinder.axis);
                        out.extend(make(
                            GraspKind::Side,
                            "side-opposite-handle",
                            c + cpr * r,
                            -cpr,
                            perp,
                            r,
                            g,
                        ));
                    }
                    None => out.extend(make(GraspKind::Side, "side", c + y * r, -y, x, r, g)),
                }
                out.extend(make(
                    GraspKind::Top,
                    "top",
                    c + z * (h / 2.0),
                    -z,
                    x,
                    h / 2.0,
                    g,
                ));
            }
        }
        Primitive::Box {
            v0,
            v1,
            extents,
            planes,
            ..
        } => {
            let cos30 = 30f64.to_radians().cos();
            for pl in planes {
                let n = pl.plane.normal;
                if n.dot(&z).abs() >= cos30 {
                    out.extend(make(
                        GraspKind::Top,
                        "top",
                        pl.centroid,
                        -z,
                        *v0,
                        extents.z / 2.0,
                        g,
                    ));
                } else if n.dot(v1).abs() >= cos30 {
                    let a = -n;
                    out.extend(make(
                        GraspKind::Side,
                        "side",
                        pl.centroid,
                        a,
                        *v0,
                        extents.y / 2.0,
                        g,
                    ));
                }
            }
        }
    }
    out
}
