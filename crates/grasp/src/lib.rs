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
//! - g'_p = g_p + approach · depth, by the gripper's [`DepthRule`]: the paper's min(half the
//!   object's depth along the approach, `max_depth`), or (default) to the widest section, and
//!   deeper within the palm's and the table's bounds where that needs less friction.
//! - The tool frame's origin is [`Gripper::tip_depth`] behind g'_p along the approach, so the
//!   fingertips close at g'_p: `pad_depth`, or less for an object so wide that the fingers meet
//!   it still splayed, their tips short of `pad_depth` (the MICO's are 18 mm out at 0.24 rad, a
//!   10 cm box; 40 mm from about 0.75 rad).
//! - ĉ_pr points from the protrusion toward the axis (horizontal), so Table III's
//!   g_p = c_c + c_r·ĉ_pr is on the side opposite the handle, and ĉ⊥pr = ĉ_pr × ĉ_a.
//! - For boxes, v1 is the major and v0 the minor principal axis of the points' horizontal
//!   spread: side grasps go on faces whose normal is along v1, top grasps on faces along ẑ,
//!   and both close along v0, across the box's thin side.
#![deny(missing_docs)]

pub mod intent;
pub mod robustness;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use primgrasp_shape::classify::{Primitive, Shape};
use serde::Deserialize;

/// How deep the fingertips go past the grasped surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepthRule {
    /// The paper's Tables II–IV: g'_p = g_p + approach · min(half the depth, `max_depth`).
    Paper,
    /// To the primitive's widest section and `depth_margin` past it (beyond the paper): the axis
    /// of a lying cylinder, the axis line of a side-grasped upright one, the equator of a sphere,
    /// the middle of a box face; half the finger length below the rim of a top-grasped can.
    /// Deeper still, in 5 mm steps, where the robustness score says the grasp needs less
    /// friction there (not for pinch grasps). Bounded by the palm
    /// (`pad_depth + palm_depth − PALM_CLEARANCE`) and by the table (the fingertips stay
    /// `TABLE_CLEARANCE` above the object's bottom).
    #[default]
    Widest,
}

impl DepthRule {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            DepthRule::Paper => "paper",
            DepthRule::Widest => "widest",
        }
    }
}

/// The palm's face must stay this far from the object's surface, m.
pub const PALM_CLEARANCE: f64 = 0.015;
/// The fingertips stay this far above the object's bottom (the table), m.
pub const TABLE_CLEARANCE: f64 = 0.01;

/// A two-finger gripper: its geometry, and how it closes.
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
    /// The paper's cap on g'_p past g_p, m ([`DepthRule::Paper`]).
    pub max_depth: f64,
    /// How far past the widest section the fingertips close, m ([`DepthRule::Widest`]). The
    /// MICO's 2 cm puts that section on the middle of the distal pad (its last 43 mm); at 1 cm,
    /// thin objects touched next to the rounded tip and slid out of it in `eval grasps`.
    #[serde(default = "mico_depth_margin")]
    pub depth_margin: f64,
    /// Finger width across the closing plane, m.
    #[serde(default = "mico_finger_width")]
    pub finger_width: f64,
    /// Finger joint closing speed, rad/s (MICO: the URDF's velocity limit, 1).
    #[serde(default = "mico_finger_speed")]
    pub finger_speed: f64,
    /// Finger joint torque limit, N·m (MICO: 1, half the URDF's effort limit of 2).
    #[serde(default = "mico_finger_torque")]
    pub finger_torque: f64,
    /// After the fingers reach the object, the time until the grip is established, s.
    #[serde(default = "mico_settle")]
    pub settle: f64,
    /// The gap between the fingertips, m, against the finger joint angle, rad, ascending in angle
    /// (MICO: computed from Kinova's meshes, MICO_KINEMATICS.md §4).
    #[serde(default = "mico_gap")]
    pub gap_by_angle: [[f64; 2]; 10],
    /// The finger knuckle (proximal joint axis) of the finger on the +x side, as [x, z] in the
    /// tool frame, m; the other finger mirrors it (MICO: sheet §4, (0.031, −0.0452)).
    #[serde(default = "mico_knuckle")]
    pub knuckle: [f64; 2],
    /// The inner (closing) face of the +x finger in the closing plane, [x, z] in the tool frame,
    /// m, from the knuckle to the fingertip, at the finger angle `inner_face_angle`; closing turns
    /// it about the knuckle (MICO: ray casts of the finger hulls, `robots/mico/hulls`).
    #[serde(default = "mico_inner_face")]
    pub inner_face: [[f64; 2]; 8],
    /// The finger joint angle at which `inner_face` is given, rad.
    #[serde(default = "mico_inner_face_angle")]
    pub inner_face_angle: f64,
    /// Each phalanx's own inner face, proximal then distal, like `inner_face` ([x, z] in the
    /// tool frame at `inner_face_angle`, knuckle to fingertip). The two overlap where the distal
    /// phalanx's upper end lies just behind the proximal one's lower end; `inner_face` is the
    /// nearer of the two. A second contact is on the other phalanx than the first
    /// ([`robustness::PAD_PRESS`]). MICO: ray casts of each finger hull alone.
    #[serde(default = "mico_phalanges")]
    pub phalanges: [[[f64; 2]; 7]; 2],
    /// Which depth rule the grasps follow (not in the file: `--grasp-depth`).
    #[serde(skip)]
    pub depth_rule: DepthRule,
}

fn mico_depth_margin() -> f64 {
    Gripper::MICO.depth_margin
}
fn mico_finger_width() -> f64 {
    Gripper::MICO.finger_width
}
fn mico_finger_speed() -> f64 {
    Gripper::MICO.finger_speed
}
fn mico_finger_torque() -> f64 {
    Gripper::MICO.finger_torque
}
fn mico_settle() -> f64 {
    Gripper::MICO.settle
}
fn mico_gap() -> [[f64; 2]; 10] {
    Gripper::MICO.gap_by_angle
}
fn mico_knuckle() -> [f64; 2] {
    Gripper::MICO.knuckle
}
fn mico_inner_face() -> [[f64; 2]; 8] {
    Gripper::MICO.inner_face
}
fn mico_inner_face_angle() -> f64 {
    Gripper::MICO.inner_face_angle
}
fn mico_phalanges() -> [[[f64; 2]; 7]; 2] {
    Gripper::MICO.phalanges
}

impl Gripper {
    /// The MICO 2-finger hand's model-derived figures (MICO_KINEMATICS.md §1.3, §4).
    pub const MICO: Gripper = Gripper {
        opening: 0.12,
        finger_length: 0.088,
        palm_depth: 0.045,
        pad_depth: 0.04,
        max_depth: 0.03,
        depth_margin: 0.02,
        finger_width: 0.023,
        finger_speed: 1.0,
        finger_torque: 1.0,
        settle: 0.3,
        gap_by_angle: [
            [0.0, 0.122],
            [0.2, 0.112],
            [0.35, 0.102],
            [0.5, 0.091],
            [0.7, 0.076],
            [0.9, 0.059],
            [1.0, 0.050],
            [1.1, 0.040],
            [1.2, 0.026],
            [1.3, 0.009],
        ],
        knuckle: [0.031, -0.0452],
        inner_face: [
            [0.0260, -0.045],
            [0.0275, -0.025],
            [0.0295, -0.005],
            [0.0305, 0.005],
            [0.0330, 0.018],
            [0.0355, 0.028],
            [0.0380, 0.038],
            [0.0395, 0.0425],
        ],
        inner_face_angle: 0.9,
        phalanges: [
            [
                [0.0258, -0.045],
                [0.0274, -0.025],
                [0.0287, -0.010],
                [0.0295, 0.000],
                [0.0303, 0.002],
                [0.0321, 0.004],
                [0.0340, 0.005],
            ],
            [
                [0.0327, -0.008],
                [0.0306, -0.006],
                [0.0297, -0.004],
                [0.0295, 0.001],
                [0.0311, 0.010],
                [0.0346, 0.025],
                [0.0394, 0.042],
            ],
        ],
        depth_rule: DepthRule::Widest,
    };

    /// The finger joint angle at which the fingertips are `width` apart, rad (linear between
    /// the rows of `gap_by_angle`, clamped to its ends).
    pub fn angle_at_gap(&self, width: f64) -> f64 {
        let t = &self.gap_by_angle;
        if width >= t[0][1] {
            return t[0][0];
        }
        for w in t.windows(2) {
            let ([a0, g0], [a1, g1]) = (w[0], w[1]);
            if width >= g1 {
                let s = if g0 > g1 {
                    (g0 - width) / (g0 - g1)
                } else {
                    1.0
                };
                return a0 + s * (a1 - a0);
            }
        }
        t[t.len() - 1][0]
    }

    /// How long the close of an object `width` wide takes from full open: the fingers reach it
    /// at the finger speed, then `settle` for the grip to build up, s.
    pub fn close_duration(&self, width: f64) -> f64 {
        self.angle_at_gap(width) / self.finger_speed + self.settle
    }

    /// The deepest the fingertips may go past the grasped surface before the palm comes within
    /// [`PALM_CLEARANCE`] of it, m (with the fingers closed to `pad_depth`).
    pub fn reach(&self) -> f64 {
        (self.pad_depth + self.palm_depth - PALM_CLEARANCE).max(0.0)
    }

    /// [`Gripper::reach`] for an object `width` wide: the fingertips stand [`Gripper::tip_depth`]
    /// in front of the tool frame's origin when they meet it.
    pub fn reach_at(&self, width: f64) -> f64 {
        (self.tip_depth(width) + self.palm_depth - PALM_CLEARANCE).max(0.0)
    }

    /// How far along the approach, from the tool frame's origin, the fingertips stand when the
    /// fingers close on an object `width` wide, m: the tip of the inner face
    /// ([`Gripper::inner_face`]) turned to [`Gripper::angle_at_gap`], at most `pad_depth`.
    /// Splayed fingers (wide objects) reach less far forward.
    pub fn tip_depth(&self, width: f64) -> f64 {
        let q = self.angle_at_gap(width);
        let tip = robustness::face_at(self, 1.0, q)
            .last()
            .map_or(self.pad_depth, |p| p[1]);
        tip.min(self.pad_depth)
    }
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
    /// The primitive's extent across the closing axis at g'_p, m (what the fingers close on).
    pub width: f64,
    /// The friction coefficient the grasp needs to hold the primitive against gravity with the
    /// gripper's grip force ([`robustness::mu_required`]; infinite: it cannot hold).
    pub mu_required: f64,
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

/// The grasp at the rule's depth, and the deepest it may go ([`Depth::cap`]).
#[allow(clippy::too_many_arguments)]
fn make(
    kind: GraspKind,
    label: &'static str,
    g_p: Point3<f64>,
    approach: Vector3<f64>,
    closing: Vector3<f64>,
    depth: Depth,
    width: f64,
    g: &Gripper,
) -> Option<(Grasp, f64)> {
    let z = approach.try_normalize(1e-9)?;
    let x = (closing - z * closing.dot(&z)).try_normalize(1e-6)?;
    let y = z.cross(&x);
    let g_p_prime = g_p + z * depth.at.max(0.0);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let origin = g_p_prime - z * g.tip_depth(width);
    let pose = Isometry3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    );
    let half = x * (g.opening / 2.0);
    let grasp = Grasp {
        kind,
        label,
        base_from_tool: pose,
        g_p,
        g_p_prime,
        g1: g_p_prime + half,
        g2: g_p_prime - half,
        width,
        mu_required: f64::INFINITY,
    };
    Some((grasp, depth.cap))
}

/// How deep g'_p lies past g_p, and how deep it may go.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Depth {
    /// The rule's depth, m.
    at: f64,
    /// The deepest the palm and the table allow, m ([`DepthRule::Widest`]; `at` otherwise): the
    /// grasp goes as deep as lowers the friction it needs ([`deepen`]).
    cap: f64,
}

/// How deep g'_p lies past g_p under the gripper's [`DepthRule`]: `paper` is the paper's depth
/// (before its cap), `widest` the depth of the widest section plus the margin, `room` what the
/// table leaves (fingertips [`TABLE_CLEARANCE`] above the object's bottom), `width` what the
/// fingers close on (the palm's reach, [`Gripper::reach_at`]).
fn depth(g: &Gripper, paper: f64, widest: f64, room: f64, width: f64) -> Depth {
    match g.depth_rule {
        DepthRule::Paper => {
            let at = paper.clamp(0.0, g.max_depth);
            Depth { at, cap: at }
        }
        DepthRule::Widest => {
            let cap = g.reach_at(width).min(room).max(0.0);
            Depth {
                at: widest.min(cap).max(0.0),
                cap,
            }
        }
    }
}

impl Depth {
    /// The rule's depth, with no deeper search.
    fn fixed(self) -> Depth {
        Depth {
            cap: self.at,
            ..self
        }
    }
}

/// The steps in which a grasp of [`DepthRule::Widest`] tries deeper poses, m.
pub const DEEPEN_STEP: f64 = 0.005;
/// How much less friction a deeper pose must need to be taken over a shallower one.
pub const DEEPEN_GAIN: f64 = 0.01;

/// `x` moved `by` further along its approach: its pose, g'_p, g1 and g2 (g_p stays).
fn shifted(x: &Grasp, by: f64) -> Grasp {
    let v = x.base_from_tool.rotation * Vector3::z() * by;
    let mut y = x.clone();
    y.base_from_tool.translation.vector += v;
    y.g_p_prime += v;
    y.g1 += v;
    y.g2 += v;
    y
}

/// The grasp `x` at its rule's depth, or deeper, down to `cap` past g_p, whichever needs the
/// least friction ([`robustness::mu_required`], scored every [`DEEPEN_STEP`]). A deeper pose is
/// judged by the worse of its own need and that of the pose one step shallower, and taken only
/// when that is [`DEEPEN_GAIN`] below the need at the rule's depth: the score's touch moves from
/// one segment of the finger's face to the next in steps, and the planner may take the pose
/// back along the approach by half its TSR's 1 cm depth tolerance when it stands too near the
/// object. The MICO's fingers meet a wide object splayed, so their distal pads squeeze it out
/// of the hand; nearer the palm the object meets faces that the fingers reach turned further
/// in, nearer parallel.
fn deepen(x: Grasp, cap: f64, shape: &Shape, g: &Gripper) -> Grasp {
    let mu = robustness::mu_required(&x, shape, g);
    let at = (x.g_p_prime - x.g_p).dot(&(x.base_from_tool.rotation * Vector3::z()));
    let room = cap - at;
    let mut best = Grasp {
        mu_required: mu,
        ..x.clone()
    };
    if room < DEEPEN_STEP / 2.0 {
        return best;
    }
    let (mut judged_best, mut prev) = (mu, mu);
    let steps = (room / DEEPEN_STEP).ceil() as usize;
    for k in 1..=steps {
        let by = (k as f64 * DEEPEN_STEP).min(room);
        let mut y = shifted(&x, by);
        y.mu_required = robustness::mu_required(&y, shape, g);
        let judged = y.mu_required.max(prev);
        prev = y.mu_required;
        if judged < judged_best - DEEPEN_GAIN {
            judged_best = judged;
            best = y;
        }
    }
    best
}

/// How far below the mean height of a box's points its top face's patch may lie, m: range
/// noise where nearly every point is on the top (a flat box seen from above).
pub const TOP_FACE_NOISE: f64 = 0.003;

/// What a pinch grasp closes on: a cup's or bowl's wall, m (the fingers close nearly shut).
const PINCH_WALL: f64 = 0.01;
/// How far below the rim a pinch grasp's fingertips close ([`DepthRule::Widest`]), m: the
/// pads' flat length ([`robustness::PAD_LENGTH`]), so that the whole pad bears on the wall. A
/// pinch holds its bowl from one side, and the weight's moment about the pads is carried by
/// their pressure along the wall, in proportion to that overlap
/// ([`robustness::pinch_moment`]): with half the pad on the wall (1.5 cm, until 2026-12-24) the
/// 0.3 kg Ceramic bowl slipped off its rim in every view of `eval grasps`, ground-truth grasps
/// too. Bounded by the table (fingertips [`TABLE_CLEARANCE`] above the object's bottom) and the
/// palm. A bowl's wall curves inward below its rim (a spherical-cap bowl of 8 cm rim radius,
/// 6 cm deep, is 9 mm inside its rim 2 cm down and 31 mm inside 4.4 cm down): the outer finger
/// presses the wall in until the inner one meets it.
pub const PINCH_DEPTH: f64 = robustness::PAD_LENGTH;

/// How far the fingers' upper edge stays below the top of a side-grasped object, m.
pub const SIDE_TOP_MARGIN: f64 = 0.01;

/// How far above the centroid a side grasp of an object of half-height `half` closes
/// ([`DepthRule::Widest`]; the paper's rule closes at the centroid): as high as the fingers stay
/// [`SIDE_TOP_MARGIN`] under the top. Two fingers let an object turn about the line between
/// their contacts, and the splayed faces touch a wide object behind its axis, so the contact line
/// runs beside the centre of mass rather than through it: hung below that line, the object
/// settles at a small tilt; level with it, gravity turns it out of the hand.
fn side_lift(g: &Gripper, half: f64) -> f64 {
    match g.depth_rule {
        DepthRule::Paper => 0.0,
        DepthRule::Widest => (half - g.finger_width / 2.0 - SIDE_TOP_MARGIN).max(0.0),
    }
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
                depth(
                    g,
                    s.radius,
                    s.radius + g.depth_margin,
                    f64::INFINITY,
                    2.0 * s.radius,
                ),
                2.0 * s.radius,
                g,
            ));
            out.extend(make(
                GraspKind::Top,
                "top",
                s.center + z * s.radius,
                -z,
                x,
                depth(
                    g,
                    s.radius,
                    s.radius + g.depth_margin,
                    2.0 * s.radius - TABLE_CLEARANCE,
                    2.0 * s.radius,
                ),
                2.0 * s.radius,
                g,
            ));
        }
        Primitive::Cylinder {
            cylinder,
            centroid,
            middle,
            height,
            upright,
            protrusion,
        } => {
            // The paper's rule measures from c_c; beyond it, from the middle of the visible
            // extent, so that c + c_h/2 is the top wherever the inliers crowd.
            let c = match g.depth_rule {
                DepthRule::Paper => centroid,
                DepthRule::Widest => middle,
            };
            let (r, h) = (cylinder.radius, *height);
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
                    // The whole pad on the wall, never deeper: the wall the pads close on is
                    // not the primitive's, so the score cannot weigh a deeper pose.
                    depth(g, h / 2.0, PINCH_DEPTH, h - TABLE_CLEARANCE, PINCH_WALL).fixed(),
                    PINCH_WALL,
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
                    depth(g, r, r + g.depth_margin, 2.0 * r - TABLE_CLEARANCE, 2.0 * r),
                    2.0 * r,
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
                            c + cpr * r + z * side_lift(g, h / 2.0),
                            -cpr,
                            perp,
                            depth(g, r, r + g.depth_margin, f64::INFINITY, 2.0 * r),
                            2.0 * r,
                            g,
                        ));
                    }
                    None => out.extend(make(
                        GraspKind::Side,
                        "side",
                        c + y * r + z * side_lift(g, h / 2.0),
                        -y,
                        x,
                        depth(g, r, r + g.depth_margin, f64::INFINITY, 2.0 * r),
                        2.0 * r,
                        g,
                    )),
                }
                out.extend(make(
                    GraspKind::Top,
                    "top",
                    c + z * (h / 2.0),
                    -z,
                    x,
                    depth(
                        g,
                        h / 2.0,
                        g.finger_length / 2.0,
                        h - TABLE_CLEARANCE,
                        2.0 * r,
                    ),
                    2.0 * r,
                    g,
                ));
            }
        }
        Primitive::Box {
            centroid,
            center,
            v0,
            v1,
            extents,
            planes,
        } => {
            let cos30 = 30f64.to_radians().cos();
            let side_depth = depth(
                g,
                extents.y / 2.0,
                extents.y / 2.0,
                f64::INFINITY,
                extents.x,
            );
            for pl in planes {
                let n = pl.plane.normal;
                if n.dot(&z).abs() >= cos30 {
                    if pl.centroid.z < centroid.z - TOP_FACE_NOISE {
                        // A box's top face is its highest surface, so it lies above the mean
                        // of its points wherever the camera stands. A level patch below that
                        // mean is not a top: the floor inside a bowl or a tray fitted as a box.
                        // Closing there would put the fingertips at the table.
                        continue;
                    }
                    out.extend(make(
                        GraspKind::Top,
                        "top",
                        pl.centroid,
                        -z,
                        *v0,
                        depth(
                            g,
                            extents.z / 2.0,
                            extents.z / 2.0,
                            extents.z - TABLE_CLEARANCE,
                            extents.x,
                        ),
                        extents.x,
                        g,
                    ));
                } else if n.dot(v1).abs() >= cos30 {
                    let a = -n;
                    out.extend(make(
                        GraspKind::Side,
                        "side",
                        pl.centroid + z * side_lift(g, extents.z / 2.0),
                        a,
                        *v0,
                        side_depth,
                        extents.x,
                        g,
                    ));
                }
            }
            // Beyond the paper: a box whose end faces (along v1) the camera did not see, one seen
            // square to its broad face, still has them where its points' extent ends; the side
            // grasp goes on the one toward the robot, closing across v0 as the paper's.
            let sides = out.iter().any(|x| x.0.kind == GraspKind::Side);
            if !sides && g.depth_rule == DepthRule::Widest {
                let out_n = if v1.dot(&toward_robot(center)) >= 0.0 {
                    *v1
                } else {
                    -*v1
                };
                out.extend(make(
                    GraspKind::Side,
                    "side",
                    center + out_n * (extents.y / 2.0),
                    -out_n,
                    *v0,
                    side_depth,
                    extents.x,
                    g,
                ));
            }
        }
    }
    out.into_iter()
        .map(|(x, cap)| deepen(x, cap, shape, g))
        .collect()
}
