//! Physics replay of a pick plan with rapier3d-f64: does the object come up?
//!
//! - **The scene**: the table (and the floor) are fixed boxes; every object is a dynamic body
//!   with its **ground-truth** solid (`primgrasp_synth::solid`): exact spheres, boxes and
//!   cylinders, mugs and bowls as compounds of convex shell pieces, meshes through parry's VHACD.
//! - **The arm**: every arm link is a kinematic body that follows the plan (FK of the linearly
//!   interpolated configuration at every step), so an arm that sweeps an object away shows up.
//!   Link shapes are the convex hulls of Kinova's own meshes (`robot.toml` `[sim] hulls`), or the
//!   URDF's collision primitives where a link has none.
//! - **The fingers**: each finger (the proximal link with its distal link at the held position,
//!   as the MICO driver reports it) is a dynamic body on a revolute joint at the URDF's finger
//!   joint, driven by a velocity motor at the finger speed under a torque limit. It closes at the
//!   plan's close time until it stalls on the object at that torque, or reaches its limit.
//! - **Contacts**: Coulomb friction μ on every contact, restitution 0.
//!
//! [`simulate`] judges the outcome after the plan's last sample plus [`SimParams::hold_s`]; see
//! [`Outcome`] for the causes and their precedence.
#![deny(missing_docs)]

pub mod contact;
mod hulls;
mod script;
mod world;

pub use hulls::{LinkHulls, BUILTIN_MICO_HULLS};
pub use script::{scripted_pick, ScriptedPick};
pub use world::{
    fingers, integration_parameters, link_poses, link_shapes, triangles, ObjectBody, ShapeCache,
    SimScene,
};

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use primgrasp_robot::Robot;
use serde::Serialize;
use std::path::PathBuf;

/// What went wrong building or running a simulation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A parameter out of its range.
    #[error("{name} = {value}: {why}")]
    Parameter {
        /// The parameter's name (as on the command line).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        why: &'static str,
    },
    /// A link hull file that cannot be read.
    #[error("{path}: {why}")]
    Hull {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// The scene file.
    #[error(transparent)]
    Scene(#[from] primgrasp_synth::SynthError),
    /// A trajectory that does not fit the robot.
    #[error("{0}")]
    Trajectory(String),
    /// An object whose shape parry cannot build.
    #[error("objects[{index}]: {why}")]
    Shape {
        /// The object's index in the scene.
        index: usize,
        /// Why.
        why: String,
    },
}

/// Simulation settings. The defaults are physical figures; see each field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimParams {
    /// Coulomb friction μ on every contact (default 0.6: rubber-like pads on cardboard or
    /// painted metal; engineering tables give 0.5–0.8 for rubber on dry cardboard, wood and
    /// painted steel).
    pub friction: f64,
    /// Physics time step, s (default 1/240).
    pub dt_s: f64,
    /// Solver iterations (rapier's substeps) per step until the close is commanded (default
    /// 8: enough for objects at rest and an arm striking them).
    pub solver_iterations: usize,
    /// Solver iterations per step from the close command on (default 32): a grip squeezed
    /// between two motor-driven fingers on the kinematic hand converges at 120 Hz contacts only
    /// with about 32 (at 8 or 16 the sanity tests' can and bottle slip).
    pub grip_solver_iterations: usize,
    /// Contact stiffness as the natural frequency of rapier's soft contact constraint, Hz
    /// (default 120; damping ratio 10). At rapier's own 30 Hz the fingers sink 6-8 mm into a
    /// gripped can or bar, through a bowl's wall; at 120 Hz about 1 mm, a rubber pad's give
    /// under 15-20 N (README, "The contact model").
    pub contact_hz: f64,
    /// Time held still after the plan's last sample before the outcome is judged, s (default 1).
    pub hold_s: f64,
    /// Factor on every object's mass (default 1; 2 for the "masses doubled" table).
    pub mass_scale: f64,
    /// Torque limit of each finger motor, N·m (from `robot.toml` `[gripper] finger_torque`).
    pub finger_torque_nm: f64,
    /// Finger closing speed, rad/s (from `robot.toml` `[gripper] finger_speed`): the motor's
    /// no-load speed; its torque falls linearly from `finger_torque_nm` at stall to 0 there.
    pub finger_speed_rad_s: f64,
    /// The finger drive's inertia reflected to the finger joint, kg·m² (default 5·10⁻³): a
    /// micro DC motor's rotor (≈ 5·10⁻⁸ kg·m², e.g. a 13 mm coreless motor) through the ≈ 300:1
    /// reduction that turns its ≈ 300 rad/s into the finger's 1 rad/s. It dominates the 20 g
    /// finger's own 4·10⁻⁵ kg·m², and is what lets the motor press with its stall torque.
    pub finger_armature_kgm2: f64,
    /// Animation frames every this many seconds (0: none).
    pub frame_every_s: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            friction: 0.6,
            dt_s: 1.0 / 240.0,
            solver_iterations: 8,
            grip_solver_iterations: 32,
            contact_hz: 120.0,
            hold_s: 1.0,
            mass_scale: 1.0,
            finger_torque_nm: 1.0,
            finger_speed_rad_s: 1.0,
            finger_armature_kgm2: 5e-3,
            frame_every_s: 0.05,
        }
    }
}

impl SimParams {
    /// Checks every field, naming the first one out of range.
    pub fn check(&self) -> Result<(), SimError> {
        let bad = |name, value, why| Err(SimError::Parameter { name, value, why });
        if !(self.friction.is_finite() && self.friction > 0.0 && self.friction <= 5.0) {
            return bad(
                "friction",
                self.friction,
                "need a friction coefficient in (0, 5]",
            );
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0 && self.dt_s <= 0.02) {
            return bad("dt_s", self.dt_s, "need a time step in (0, 0.02] s");
        }
        if !(1..=256).contains(&self.solver_iterations) {
            return bad(
                "solver_iterations",
                self.solver_iterations as f64,
                "need 1 to 256 substeps",
            );
        }
        if !(1..=256).contains(&self.grip_solver_iterations) {
            return bad(
                "grip_solver_iterations",
                self.grip_solver_iterations as f64,
                "need 1 to 256 substeps",
            );
        }
        if !(self.contact_hz.is_finite() && self.contact_hz > 0.0 && self.contact_hz <= 1000.0) {
            return bad(
                "contact_hz",
                self.contact_hz,
                "need a contact natural frequency in (0, 1000] Hz",
            );
        }
        if !(self.hold_s.is_finite() && (0.0..=60.0).contains(&self.hold_s)) {
            return bad("hold_s", self.hold_s, "need seconds in [0, 60]");
        }
        if !(self.mass_scale.is_finite() && self.mass_scale > 0.0 && self.mass_scale <= 100.0) {
            return bad("mass_scale", self.mass_scale, "need a factor in (0, 100]");
        }
        if !(self.finger_torque_nm.is_finite() && self.finger_torque_nm > 0.0) {
            return bad(
                "finger_torque_nm",
                self.finger_torque_nm,
                "need a torque > 0 N·m",
            );
        }
        if !(self.finger_speed_rad_s.is_finite() && self.finger_speed_rad_s > 0.0) {
            return bad(
                "finger_speed_rad_s",
                self.finger_speed_rad_s,
                "need a speed > 0 rad/s",
            );
        }
        if !(self.finger_armature_kgm2.is_finite() && self.finger_armature_kgm2 >= 0.0) {
            return bad(
                "finger_armature_kgm2",
                self.finger_armature_kgm2,
                "need an inertia >= 0 kg·m²",
            );
        }
        if !(self.frame_every_s.is_finite() && self.frame_every_s >= 0.0) {
            return bad("frame_every_s", self.frame_every_s, "need seconds >= 0");
        }
        Ok(())
    }
}

/// A joint trajectory to replay: positions of the robot's planning joints every `dt_s`, and
/// when the gripper is commanded to close.
#[derive(Debug, Clone, Copy)]
pub struct Trajectory<'a> {
    /// Positions, rad, in `robot.joint_names` order.
    pub points: &'a [Vec<f64>],
    /// Sample period, s.
    pub dt_s: f64,
    /// When the close command is given, s from the start.
    pub close_time_s: f64,
}

/// How one simulated pick ended. When it is not [`Outcome::Held`], the first cause that applies
/// in this order is given: collision, knocked, missed, slipped, disturbed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The target is ≥ 5 cm above its start height, touches both fingers, and no other object
    /// moved more than 2 cm or tipped.
    Held,
    /// An arm link (fingers included) pushed the table or another object before the close, or a
    /// link other than the fingers pushed the target.
    Collision,
    /// The target moved more than 2 cm or tipped before the close.
    Knocked,
    /// No contact with both fingers when the lift starts.
    Missed,
    /// Contact with a finger lost during the lift or the hold (or the target not held 5 cm up).
    Slipped,
    /// Another object moved more than 2 cm or tipped.
    Disturbed,
}

impl Outcome {
    /// Every outcome, held first, then the failure causes in precedence order.
    pub const ALL: [Outcome; 6] = [
        Outcome::Held,
        Outcome::Collision,
        Outcome::Knocked,
        Outcome::Missed,
        Outcome::Slipped,
        Outcome::Disturbed,
    ];

    /// The JSON name.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Held => "held",
            Outcome::Collision => "collision",
            Outcome::Knocked => "knocked",
            Outcome::Missed => "missed",
            Outcome::Slipped => "slipped",
            Outcome::Disturbed => "disturbed",
        }
    }
}

/// The judging thresholds of [`Outcome`].
pub mod judge {
    /// The target must end at least this far above its start height, m.
    pub const LIFTED_M: f64 = 0.05;
    /// Another object (or the target before the close) moving more than this, m, is disturbed.
    pub const MOVED_M: f64 = 0.02;
    /// A body whose initially-up direction turns more than this has tipped, degrees.
    pub const TIPPED_DEG: f64 = 20.0;
    /// A link pressing on the table or an object with more than this force is a collision, N.
    pub const PUSH_N: f64 = 0.5;
    /// A kinematic link reaching this deep into the table is a collision, m.
    pub const PENETRATION_M: f64 = 0.002;
    /// A finger whose contact with the target lapses for longer than this has lost it, s.
    pub const LOST_S: f64 = 0.1;
}

/// One animation frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Frame {
    /// s from the start.
    pub t_s: f64,
    /// The arm's planning joints, rad.
    pub q: Vec<f64>,
    /// The two finger joints, rad.
    pub fingers: [f64; 2],
    /// Every object's body pose in the base frame (x y z qx qy qz qw).
    pub objects: Vec<[f64; 7]>,
}

/// The result of one simulated pick.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimReport {
    /// How it ended.
    pub outcome: Outcome,
    /// One sentence on why.
    pub detail: String,
    /// The target's index among the scene's objects.
    pub target: usize,
    /// The target's final height above its start, m.
    pub lift_height_m: f64,
    /// Normal force of each finger on the target when the lift starts, N.
    pub grip_force_n: [f64; 2],
    /// The finger joints when the lift starts, rad.
    pub grip_angle_rad: [f64; 2],
    /// How deep the fingers reach into the target when the lift starts, m (the deepest contact
    /// point of either finger; 0 without contact): the contact model's compliance.
    pub finger_penetration_m: f64,
    /// How far the target moved relative to the tool from the lift start to the end, m.
    pub slip_m: f64,
    /// When the lift starts, s.
    pub lift_start_s: f64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// The largest displacement of any other object, m.
    pub max_other_displacement_m: f64,
    /// Animation frames (empty with `frame_every_s = 0`; not in the JSON).
    #[serde(skip)]
    pub frames: Vec<Frame>,
}

/// Replays `trajectory` on `robot` in `scene` and judges whether object `target` is held.
pub fn simulate(
    robot: &Robot,
    hulls: &LinkHulls,
    scene: &SimScene,
    trajectory: &Trajectory<'_>,
    target: usize,
    params: &SimParams,
) -> Result<SimReport, SimError> {
    params.check()?;
    check_trajectory(robot, trajectory)?;
    if target >= scene.objects.len() {
        return Err(SimError::Trajectory(format!(
            "target object {target}: the scene has {} objects",
            scene.objects.len()
        )));
    }
    let mut w = world::SimWorld::new(robot, hulls, scene, &trajectory.points[0], params)?;
    w.run(trajectory, target, params)
}

fn check_trajectory(robot: &Robot, t: &Trajectory<'_>) -> Result<(), SimError> {
    let n = robot.joint_names.len();
    if t.points.len() < 2 {
        return Err(SimError::Trajectory(
            "the trajectory needs at least 2 points".into(),
        ));
    }
    if !(t.dt_s.is_finite() && t.dt_s > 0.0) {
        return Err(SimError::Trajectory(format!(
            "sample period {} s: need > 0",
            t.dt_s
        )));
    }
    if let Some((i, p)) = t
        .points
        .iter()
        .enumerate()
        .find(|(_, p)| p.len() != n || p.iter().any(|x| !x.is_finite()))
    {
        return Err(SimError::Trajectory(format!(
            "points[{i}]: need {n} finite joint values, got {}",
            p.len()
        )));
    }
    if !(t.close_time_s.is_finite() && t.close_time_s >= 0.0) {
        return Err(SimError::Trajectory(format!(
            "close time {} s: need >= 0",
            t.close_time_s
        )));
    }
    Ok(())
}

/// The angle between the initially-up direction of a body and its current one, degrees.
pub fn tilt_deg(start: &Isometry3<f64>, now: &Isometry3<f64>) -> f64 {
    let up_body = start.rotation.inverse() * Vector3::z();
    let up_now = now.rotation * up_body;
    up_now
        .dot(&Vector3::z())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// x y z qx qy qz qw of a pose.
pub fn xyz_xyzw(p: &Isometry3<f64>) -> [f64; 7] {
    let t = p.translation.vector;
    let q: &UnitQuaternion<f64> = &p.rotation;
    [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
}
