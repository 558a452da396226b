//! Grasp → TSR: each grasp kind on each primitive gets tolerances from its geometry.
//!
//! The TSR frame w is put where the grasp's freedom is a rotation or a slide about w's axes:
//!
//! | grasp | w origin | free / bounded |
//! |---|---|---|
//! | sphere, any | sphere centre, axes of the tool | yaw (spin about the approach) free; roll, pitch ± `sphere_tilt` (rolling the tool over the ball); depth ± `depth` |
//! | upright cylinder, `top` | top-face centre, axes of the tool | yaw (about the axis) free; x, y ± `lateral`; depth ± `depth`; roll, pitch ± `tilt` |
//! | upright cylinder, `side` / `side-opposite-handle` | on the axis at grasp height; y = axis | slide along the axis ± min(`slide`, room left by the fingers); pitch (about the axis) ± `around` (± `around_handle` opposite a handle); depth ± `depth` |
//! | lying cylinder, `top-lateral` | on the axis below g_p; y = axis | slide along the axis ± min(`slide`, room); pitch (rolling over the axis) ± `around`; depth ± `depth` |
//! | wide cylinder, `pinch-rim` | top of the axis; z = approach | yaw (along the rim, about the axis) ± `rim`; depth ± `depth`; roll, pitch ± `tilt` |
//! | box, `top` / `side` | face centre, axes of the tool | slide across the closing axis ± min(`slide`, room on the face); along the closing axis ± `lateral`; depth + `depth`, and back at most `depth` where the fingertips stay `pad_overlap` past the face's edge; yaw (about the approach) ± `box_yaw`; roll ± `tilt`; pitch (tilting the closing axis) ± `tilt`, less where the higher fingertip would come nearer the edge than `pad_overlap` |
//!
//! "Room" is how far the fingers (width `finger_width`) can slide before they leave the face or
//! the visible length: (extent − finger_width)/2, and never negative.

use crate::{Tsr, TsrError};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use primgrasp_grasp::{Grasp, GraspKind};
use primgrasp_shape::classify::{Primitive, Shape};
use serde::{Deserialize, Serialize};

/// Tolerances of the grasp TSRs, m and rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TsrParams {
    /// Depth tolerance along the approach, each way (m).
    pub depth: f64,
    /// Sideways tolerance of the fingertip centre where the geometry fixes it (m).
    pub lateral: f64,
    /// Largest slide along a cylinder's axis or a box face (m).
    pub slide: f64,
    /// Finger width across the closing axis (MICO: 23 mm, MICO_KINEMATICS.md §4).
    pub finger_width: f64,
    /// Tilt of the approach allowed where the geometry does not free it (rad).
    pub tilt: f64,
    /// Tilt over a sphere (rad).
    pub sphere_tilt: f64,
    /// Rotation about a cylinder's axis for side and top-lateral grasps (rad).
    pub around: f64,
    /// The same, opposite a handle (rad): the fingers must stay clear of it.
    pub around_handle: f64,
    /// Rotation along a rim for pinch grasps (rad).
    pub rim: f64,
    /// Yaw about the approach on a box face (rad).
    pub box_yaw: f64,
    /// How far past a box's face edge the fingertips stay, at least, when the TSR backs the
    /// tool off or tilts the closing axis (m; the nominal's own depth where that is less). The
    /// gripper's `depth_margin` (MICO: 2 cm, the middle of the distal pad): nearer the edge the
    /// pads meet it beside their rounded tips and slide over it (traced in the simulator on a
    /// 3.5 cm soap box whose top grasp was backed off 1 cm and tilted 10°: slipped at μ 1.0).
    #[serde(default = "default_pad_overlap")]
    pub pad_overlap: f64,
}

fn default_pad_overlap() -> f64 {
    primgrasp_grasp::Gripper::MICO.depth_margin
}

impl Default for TsrParams {
    fn default() -> Self {
        TsrParams {
            depth: 0.01,
            lateral: 0.005,
            slide: 0.02,
            finger_width: 0.023,
            tilt: 10f64.to_radians(),
            sphere_tilt: 30f64.to_radians(),
            around: 30f64.to_radians(),
            around_handle: 20f64.to_radians(),
            rim: 30f64.to_radians(),
            box_yaw: 10f64.to_radians(),
            pad_overlap: default_pad_overlap(),
        }
    }
}

fn frame(origin: Point3<f64>, x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> Isometry3<f64> {
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// A frame at `origin` whose y axis is `axis` (signed like the tool's y) and whose z is the
/// tool's approach made perpendicular to it.
fn axis_frame(origin: Point3<f64>, axis: Vector3<f64>, tool: &Isometry3<f64>) -> Isometry3<f64> {
    let ty = tool.rotation * Vector3::y();
    let tz = tool.rotation * Vector3::z();
    let y = if axis.dot(&ty) < 0.0 { -axis } else { axis };
    let z = (tz - y * tz.dot(&y)).try_normalize(1e-9).unwrap_or(tz);
    let x = y.cross(&z);
    frame(origin, x, y, z)
}

fn room(extent: f64, p: &TsrParams) -> f64 {
    ((extent - p.finger_width) / 2.0).clamp(0.0, p.slide)
}

/// How far fingers at `along` from the middle of an extent of half-length `half` can slide
/// (down, up) and stay on it, each at most `slide`.
fn slide_room(half: f64, along: f64, p: &TsrParams) -> (f64, f64) {
    let room = |r: f64| (r - p.finger_width / 2.0).clamp(0.0, p.slide);
    (room(half + along), room(half - along))
}

/// The TSR of `grasp`, one of the grasps of `shape`.
pub fn grasp_tsr(grasp: &Grasp, shape: &Shape, p: &TsrParams) -> Result<Tsr, TsrError> {
    use std::f64::consts::PI;
    let tool = grasp.base_from_tool;
    let at_tool = |origin: Point3<f64>| {
        Isometry3::from_parts(Translation3::from(origin.coords), tool.rotation)
    };
    let (t0w, bounds) = match (&shape.primitive, grasp.kind) {
        (Primitive::Sphere(s), _) => (
            at_tool(s.center),
            [
                [0.0, 0.0],
                [0.0, 0.0],
                [-p.depth, p.depth],
                [-p.sphere_tilt, p.sphere_tilt],
                [-p.sphere_tilt, p.sphere_tilt],
                [-PI, PI],
            ],
        ),
        (
            Primitive::Cylinder {
                cylinder, centroid, ..
            },
            GraspKind::Pinch,
        ) => {
            // On the axis at the grasp's height (the rim's top).
            let top = centroid + cylinder.axis * (grasp.g_p - centroid).dot(&cylinder.axis);
            (
                at_tool(top),
                [
                    [0.0, 0.0],
                    [0.0, 0.0],
                    [-p.depth, p.depth],
                    [-p.tilt, p.tilt],
                    [-p.tilt, p.tilt],
                    [-p.rim, p.rim],
                ],
            )
        }
        (
            Primitive::Cylinder {
                cylinder, centroid, ..
            },
            GraspKind::Top,
        ) if grasp.label == "top" => (
            at_tool(centroid + cylinder.axis * (grasp.g_p - centroid).dot(&cylinder.axis)),
            [
                [-p.lateral, p.lateral],
                [-p.lateral, p.lateral],
                [-p.depth, p.depth],
                [-p.tilt, p.tilt],
                [-p.tilt, p.tilt],
                [-PI, PI],
            ],
        ),
        (
            Primitive::Cylinder {
                cylinder,
                middle,
                height,
                protrusion,
                ..
            },
            _,
        ) => {
            // Side grasps and top-lateral grasps: about and along the axis, the room measured
            // from the middle of the visible length.
            let a = cylinder.axis;
            let along = (grasp.g_p_prime - middle).dot(&a);
            let origin = middle + a * along;
            // Keep the fingers on the visible length: room on each side of the grasp height.
            let (down, up) = slide_room(height / 2.0, along, p);
            let around = if protrusion.is_some() && grasp.kind == GraspKind::Side {
                p.around_handle
            } else {
                p.around
            };
            let t0w = axis_frame(origin, a, &tool);
            // The frame's y is ±axis; slide bounds follow its sign.
            let ya = t0w.rotation * Vector3::y();
            let (lo, hi) = if ya.dot(&a) >= 0.0 {
                (-down, up)
            } else {
                (-up, down)
            };
            (
                t0w,
                [
                    [-p.lateral, p.lateral],
                    [lo, hi],
                    [-p.depth, p.depth],
                    [-p.tilt, p.tilt],
                    [-around, around],
                    [-p.tilt, p.tilt],
                ],
            )
        }
        (
            Primitive::Box {
                extents, center, ..
            },
            kind,
        ) => {
            // Slide across the closing axis (tool y): along v1 on the top face, vertically on a
            // side face, where the fingers stay on the face from the grasp's height (side grasps
            // close above the middle: less room up than down).
            let (lo, hi) = if kind == GraspKind::Top {
                let s = room(extents.y, p);
                (-s, s)
            } else {
                let (down, up) = slide_room(extents.z / 2.0, grasp.g_p_prime.z - center.z, p);
                if (tool.rotation * Vector3::y()).z >= 0.0 {
                    (-down, up)
                } else {
                    (-up, down)
                }
            };
            // The fingertips stay `pad_overlap` past the face edge they enter over (the
            // nominal's depth where that is less): what the nominal has beyond it is the slack
            // for a pitch of the closing axis (which raises one fingertip by half the width
            // times its sine) and then for backing off.
            let depth = (grasp.g_p_prime - grasp.g_p).dot(&(tool.rotation * Vector3::z()));
            let slack = (depth - p.pad_overlap.min(depth)).max(0.0);
            let half = (grasp.width / 2.0).max(1e-9);
            let pitch = p.tilt.min((slack / half).min(1.0).asin());
            let back = p.depth.min((slack - half * pitch.sin()).max(0.0));
            (
                at_tool(grasp.g_p_prime),
                [
                    [-p.lateral, p.lateral],
                    [lo, hi],
                    [-back, p.depth],
                    [-p.tilt, p.tilt],
                    [-pitch, pitch],
                    [-p.box_yaw, p.box_yaw],
                ],
            )
        }
    };
    Tsr::new(t0w, t0w.inverse() * tool, bounds)
}
