//! Pick planning: start → pre-grasp by OMPL's RRT-Connect, a straight approach to the grasp,
//! the gripper closing, and a straight lift with the object attached; smoothed by a Clarabel QP,
//! timed to the joint limits, and re-validated densely.

use crate::feasible::{Checker, Reason, Verdict};
use crate::smooth::smooth;
use crate::traj::{time_path, time_segments, within_limits};
use nalgebra::{Isometry3, Translation3, Vector3};
use primgrasp_grasp::Grasp;
use primgrasp_ompl_sys::{RrtConnect, Status};
use primgrasp_robot::{IkOptions, IkSolver, Robot};
use primgrasp_shape::classify::Shape;
use primgrasp_world::convert::pose_to_parry;
use primgrasp_world::{Obstacle, ObstacleKind, RobotCollider, World};
use std::time::{Duration, Instant};

/// Settings of pick planning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickParams {
    /// RRT-Connect time limit per grasp, s.
    pub plan_time: f64,
    /// OMPL path simplifier time, s (`f64::INFINITY`, the default: OMPL's `simplifyMax`, to
    /// convergence, so that a seed gives the same plan and check count on any machine; a time
    /// limit made `rrt_validity_checks` vary from run to run).
    pub simplify_time: f64,
    /// RRT-Connect range, rad (0: OMPL's default, a fifth of the space's extent).
    pub range: f64,
    /// Collision-check resolution along joint-space edges, rad (OMPL's motion validator and the
    /// dense re-validation).
    pub resolution: f64,
    /// Largest tool motion between collision checks, m.
    pub tool_step: f64,
    /// Lift height after closing, m.
    pub lift: f64,
    /// Output sample rate, Hz.
    pub rate_hz: f64,
    /// QP trust region around the collision-free path, rad (halved on collision, 3 times).
    pub trust_region: f64,
    /// Time the gripper is given to close, s; `None` (default): as long as the gripper needs
    /// for the grasp's width (`Gripper::close_duration`: the finger travel at the finger speed,
    /// plus the settle time).
    pub close_time: Option<f64>,
    /// Distinct pre-grasp configurations offered to RRT-Connect as goal states.
    pub goal_states: usize,
    /// QP knots every this many samples (20 at 100 Hz: 0.2 s).
    pub knot_every: usize,
    /// Factor on the robot's joint velocity limits for the timing, in (0, 1] (MoveIt's MICO
    /// configuration runs at 0.35 rad/s against the URDF's 0.628 for joints 1–3: 0.557).
    pub velocity_scale: f64,
    /// Grasps that hold at this friction coefficient (`robustness::mu_required` ≤ it) are
    /// tried first, nearest pre-grasp first; then the others, least friction needed first
    /// (beyond the paper); 0 ranks by joint distance alone.
    pub design_friction: f64,
    /// Seed of RRT-Connect and its simplifier: grasp k of object `id` is planned with a planner
    /// seeded from (seed, id, k), so the same seed gives the same plan in any thread and process
    /// (the IK seeds are `FeasibilityParams::seed`).
    pub seed: u64,
}

impl Default for PickParams {
    fn default() -> Self {
        PickParams {
            plan_time: 1.0,
            simplify_time: f64::INFINITY,
            range: 0.0,
            resolution: 0.01,
            tool_step: 0.005,
            lift: 0.10,
            rate_hz: 100.0,
            trust_region: 0.1,
            close_time: None,
            goal_states: 4,
            knot_every: 20,
            velocity_scale: 1.0,
            design_friction: 0.3,
            seed: 0,
        }
    }
}

/// One grasp's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Attempt {
    /// Object id.
    pub object_id: usize,
    /// Index of the grasp in the object's list.
    pub grasp_index: usize,
    /// The grasp's label.
    pub label: &'static str,
    /// Planned, or why it was not.
    pub outcome: AttemptOutcome,
}

/// The stage at which a feasible grasp found no plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum PlanStage {
    /// The start configuration is in collision or outside the joint limits.
    Start,
    /// The straight approach to the grasp or the lift after it (IK, a wrist flip, a
    /// continuous joint wrapping, a collision), or no pre-grasp configuration at all.
    Cartesian,
    /// RRT-Connect from the start to the pre-grasp (set-up or search).
    Transit,
    /// Timing within the joint limits, smoothing, or the dense re-validation.
    Timing,
}

impl PlanStage {
    /// The stage's code, as the JSON and the scene files' `expect.reasons` name it.
    pub fn code(self) -> &'static str {
        match self {
            PlanStage::Start => "start",
            PlanStage::Cartesian => "cartesian",
            PlanStage::Transit => "transit",
            PlanStage::Timing => "timing",
        }
    }
}

/// What became of one grasp in [`pick`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum AttemptOutcome {
    /// Planned: the plan returned is this grasp's.
    Planned,
    /// Rejected by the feasibility checks before planning.
    Rejected {
        /// The reason.
        reason: Reason,
        /// The sentence that goes with it.
        detail: String,
    },
    /// Feasible, but planning failed.
    Failed {
        /// Where.
        stage: PlanStage,
        /// Why, in one sentence.
        detail: String,
    },
}

impl AttemptOutcome {
    /// Whether this grasp was planned.
    pub fn is_planned(&self) -> bool {
        matches!(self, AttemptOutcome::Planned)
    }

    /// The outcome's code: `planned`, a feasibility reason's (`out_of_reach`, …) or a planning
    /// stage's (`start`, `cartesian`, `transit`, `timing`).
    pub fn code(&self) -> &'static str {
        match self {
            AttemptOutcome::Planned => "planned",
            AttemptOutcome::Rejected { reason, .. } => reason.code(),
            AttemptOutcome::Failed { stage, .. } => stage.code(),
        }
    }
}

/// The text the CLI prints and its JSON carries: `planned`, `code: detail` for a rejection,
/// the failure's sentence otherwise.
impl std::fmt::Display for AttemptOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AttemptOutcome::Planned => f.write_str("planned"),
            AttemptOutcome::Rejected { reason, detail } => write!(f, "{}: {detail}", reason.code()),
            AttemptOutcome::Failed { detail, .. } => f.write_str(detail),
        }
    }
}

/// A planning failure at a stage.
type Failure = (PlanStage, String);

/// Time per stage, ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PickTimes {
    /// Feasibility checks of the grasps.
    pub feasibility_ms: f64,
    /// RRT-Connect (with OMPL's simplifier).
    pub rrt_ms: f64,
    /// Approach and lift IK and checks.
    pub cartesian_ms: f64,
    /// QP smoothing, timing and dense re-validation.
    pub smoothing_ms: f64,
    /// Of which the Clarabel QPs.
    pub qp_ms: f64,
    /// Of which the dense re-validation.
    pub revalidation_ms: f64,
}

/// A planned pick.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Sample period, s.
    pub dt: f64,
    /// Joint positions every `dt`, rad.
    pub points: Vec<Vec<f64>>,
    /// Sample at the pre-grasp.
    pub pregrasp_index: usize,
    /// Sample at the grasp (the gripper closes here).
    pub grasp_index: usize,
    /// How long the arm holds still at the grasp for the close, s (the lift starts after it).
    pub close_duration_s: f64,
    /// Last sample, lifted.
    pub lift_index: usize,
    /// The object picked.
    pub object_id: usize,
    /// The grasp picked (index in its object's list) and the grasp itself.
    pub grasp_index_in_object: usize,
    /// The grasp.
    pub grasp: Grasp,
    /// The grasp's TSR (the tool is inside it at `grasp_index`).
    pub tsr: primgrasp_tsr::Tsr,
    /// The friction coefficient the grasp needs where the trajectory executes it (the tool at
    /// `grasp_index`, somewhere in the TSR): [`primgrasp_grasp::robustness::mu_required`] of
    /// the grasp moved there (`grasp.mu_required` is the nominal pose's); NaN where the score
    /// has no answer.
    pub executed_mu_required: f64,
    /// Whether the QP result was kept (false: collided at every trust region, reference kept).
    pub smoothed: bool,
    /// Trust region used, rad.
    pub trust_region: f64,
    /// Waypoints of the RRT-Connect path after simplification.
    pub rrt_waypoints: usize,
    /// OMPL validity checks.
    pub rrt_checks: u64,
    /// The joint velocity limits the plan is timed to, rad/s (the robot's × `velocity_scale`).
    pub velocity_limits: Vec<f64>,
    /// The clearance every link kept from the table and the objects (but the fingers from the
    /// target) at every checked sample, m: the checker's [`RobotCollider::clearance`].
    pub clearance_m: f64,
    /// Stage times.
    pub times: PickTimes,
}

/// The candidates: (object id, shape, grasps).
pub type Candidates<'a> = [(usize, &'a Shape, &'a [Grasp])];

/// Plans a pick of the first grasp (in preference order) that can be planned. Preference:
/// feasible grasps, nearest pre-grasp (joint space, from `start`) first. Every grasp's outcome is
/// returned either way.
pub fn pick(
    checker: &Checker<'_>,
    candidates: &Candidates<'_>,
    start: &[f64],
    params: &PickParams,
) -> (Option<Plan>, Vec<Attempt>) {
    let robot = checker.robot;
    let t0 = Instant::now();
    let mut attempts = Vec::new();
    let mut feasible = Vec::new();
    for (id, shape, grasps) in candidates {
        for (k, g) in grasps.iter().enumerate() {
            let v = checker.check(*id, g, shape, k as u64);
            match &v {
                Verdict::Feasible {
                    pregrasp_q,
                    mu_required,
                    ..
                } => {
                    let d = crate::traj::dist(&robot.arm.nearest_turn(pregrasp_q, start), start);
                    // What the grasp needs where the arm will hold it: at the pose reached
                    // inside its TSR, which is the nominal one unless that could not be used.
                    let mu = *mu_required;
                    let weak = params.design_friction > 0.0
                        && (mu.is_nan() || mu > params.design_friction);
                    // Among the weak grasps, the least demanding first.
                    let need = if weak && mu.is_finite() {
                        mu
                    } else if weak {
                        f64::INFINITY
                    } else {
                        0.0
                    };
                    feasible.push((weak, need, d, *id, k, g.clone(), *shape, v));
                }
                Verdict::Rejected { reason, detail, .. } => attempts.push(Attempt {
                    object_id: *id,
                    grasp_index: k,
                    label: g.label,
                    outcome: AttemptOutcome::Rejected {
                        reason: *reason,
                        detail: detail.clone(),
                    },
                }),
            }
        }
    }
    let mut times = PickTimes {
        feasibility_ms: t0.elapsed().as_secs_f64() * 1e3,
        ..PickTimes::default()
    };
    feasible.sort_by(|a, b| {
        a.0.cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2.total_cmp(&b.2))
            .then(a.3.cmp(&b.3))
            .then(a.4.cmp(&b.4))
    });
    if checker.contact_at(start, None).is_some() || !robot.arm.within_limits(start, 1e-9) {
        let why = match checker.contact_at(start, None) {
            Some(c @ primgrasp_world::Contact::Near { .. }) => {
                format!("start configuration closer to an obstacle than the clearance: {c}")
            }
            Some(c) => format!("start configuration in collision: {c}"),
            None => "start configuration outside the joint limits".into(),
        };
        for (_, _, _, id, k, g, ..) in &feasible {
            attempts.push(Attempt {
                object_id: *id,
                grasp_index: *k,
                label: g.label,
                outcome: AttemptOutcome::Failed {
                    stage: PlanStage::Start,
                    detail: why.clone(),
                },
            });
        }
        return (None, attempts);
    }
    for (_, _, _, id, k, g, shape, v) in feasible {
        match plan_one(checker, id, k, &g, shape, &v, start, params, &mut times) {
            Ok(mut plan) => {
                attempts.push(Attempt {
                    object_id: id,
                    grasp_index: k,
                    label: g.label,
                    outcome: AttemptOutcome::Planned,
                });
                plan.times = times;
                return (Some(plan), attempts);
            }
            Err((stage, detail)) => attempts.push(Attempt {
                object_id: id,
                grasp_index: k,
                label: g.label,
                outcome: AttemptOutcome::Failed { stage, detail },
            }),
        }
    }
    (None, attempts)
}

/// The bounds RRT-Connect and the smoother work in: a continuous joint's are one turn either
/// side of `start`, the others' their limits.
fn plan_bounds(arm: &primgrasp_robot::kin::Arm, start: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let tau = std::f64::consts::TAU;
    (0..arm.dof())
        .map(|j| match (arm.continuous[j], start.get(j)) {
            (true, Some(&s)) => (s - tau, s + tau),
            _ => (arm.lower[j], arm.upper[j]),
        })
        .unzip()
}

/// The planner's validity test: within the limits and free of every contact.
fn validity(
    robot: &Robot,
    collider: &RobotCollider,
    world: &World,
) -> impl Fn(&[f64]) -> bool + Send + 'static {
    let tree = robot.tree.clone();
    let arm = robot.arm.clone();
    let collider = collider.clone();
    let world = world.clone();
    move |q: &[f64]| {
        if !arm.within_limits(q, 1e-9) {
            return false;
        }
        let mut poses = Vec::with_capacity(tree.links.len());
        tree.link_poses(q, &mut poses);
        collider
            .first_contact(&poses, &world, &|_, _| false)
            .is_none()
    }
}

/// IK along a straight tool line from configuration `from` to `to_pose`, every `step` m.
fn straight_line(
    robot: &Robot,
    from: &[f64],
    to_pose: &Isometry3<f64>,
    step: f64,
    seed: u64,
) -> Result<Vec<Vec<f64>>, String> {
    let a = robot.arm.fk(from);
    let d = (to_pose.translation.vector - a.translation.vector).norm();
    let n = ((d / step).ceil() as usize).max(1);
    let mut ik = IkSolver::new(
        &robot.arm,
        IkOptions {
            budget: Duration::from_millis(20),
            max_attempts: 1,
            seed,
            ..IkOptions::default()
        },
    );
    let mut out = vec![from.to_vec()];
    for i in 1..=n {
        let t = i as f64 / n as f64;
        let p = a.translation.vector.lerp(&to_pose.translation.vector, t);
        let r = a.rotation.slerp(&to_pose.rotation, t);
        let target = Isometry3::from_parts(Translation3::from(p), r);
        let prev = out.last().cloned().unwrap_or_default();
        let q = ik
            .solve(&target, &prev)
            .map_err(|_| format!("no IK solution {:.3} m along the straight line", d * t))?;
        if ik.gap(&q, &prev) > 0.25 {
            return Err(format!(
                "the straight line needs a {:.2} rad joint jump {:.3} m along (a wrist flip)",
                ik.gap(&q, &prev),
                d * t
            ));
        }
        // A continuous joint crossing its ±π bound would jump by 2π in the plan: the planning
        // space bounds continuous joints to one turn (robot.continuous_bounds).
        if let Some(j) = (0..q.len()).find(|&j| (q[j] - prev[j]).abs() > 0.25) {
            return Err(format!(
                "{} would wrap past its bound {:.3} m along the straight line",
                robot.joint_names[j],
                d * t
            ));
        }
        out.push(q);
    }
    Ok(out)
}

/// What the plan carries at each phase, for collision checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Free motion: nothing may touch.
    Transit,
    /// The approach and the grasp: the fingers may touch the target.
    Approach,
    /// Lifting: the target rides with the tool, touching the fingers and the hand only.
    Lift,
}

/// Collision checks along a plan, shared by planning and `validate`.
pub struct PlanChecker<'a> {
    checker: &'a Checker<'a>,
    target: usize,
    world_without: World,
    held: Option<Obstacle>,
    touch_links: Vec<usize>,
}

impl<'a> PlanChecker<'a> {
    /// Checks for picking object `target` with `checker`'s robot and world.
    pub fn new(checker: &'a Checker<'a>, target: usize) -> Self {
        let mut world_without = checker.world.clone();
        let held = world_without.remove_object(target);
        let robot = checker.robot;
        let mut touch_links = checker.fingers.clone();
        if let Some(p) = robot.tree.links[robot.tip].parent {
            // The tool's parent (the hand) too; and its own fixed parents up to a moving joint.
            let mut l = Some(p);
            while let Some(i) = l {
                touch_links.push(i);
                if !robot.tree.links[i].joint_is_fixed() {
                    break;
                }
                l = robot.tree.links[i].parent;
            }
        }
        PlanChecker {
            checker,
            target,
            world_without,
            held,
            touch_links,
        }
    }

    /// The first contact at `q` in `phase`; `grasp_tool` is the tool pose at the grasp (for the
    /// attached object during the lift).
    pub fn contact(&self, q: &[f64], phase: Phase, grasp_tool: &Isometry3<f64>) -> Option<String> {
        match phase {
            Phase::Transit => self.checker.contact_at(q, None).map(|c| c.to_string()),
            Phase::Approach => self
                .checker
                .contact_at(q, Some(self.target))
                .map(|c| c.to_string()),
            Phase::Lift => {
                let robot = self.checker.robot;
                let mut poses = Vec::new();
                robot.tree.link_poses(q, &mut poses);
                if let Some(c) =
                    self.checker
                        .collider
                        .first_contact(&poses, &self.world_without, &|_, _| false)
                {
                    return Some(c.to_string());
                }
                let held = self.held.as_ref()?;
                let tool = poses[robot.tip];
                let moved = tool * grasp_tool.inverse();
                let lifted = moved.translation.vector.z;
                let pose = pose_to_parry(&moved) * held.pose;
                // The hull rests on the table at the start of the lift.
                let skip = |k: ObstacleKind| k == ObstacleKind::Table && lifted < 0.005;
                if let Some(k) = self.world_without.first_hit(&held.shape, &pose, &skip) {
                    return Some(format!(
                        "the held object {} with {}",
                        self.target,
                        match k {
                            ObstacleKind::Table => "the table".to_string(),
                            ObstacleKind::Object(i) => format!("object {i}"),
                        }
                    ));
                }
                self.checker
                    .collider
                    .link_hit(&poses, &held.shape, &pose, &self.touch_links)
                    .map(|l| format!("the held object {} with {l}", self.target))
            }
        }
    }

    /// The first contact along consecutive samples, at `params`' resolutions.
    pub fn path_contact(
        &self,
        samples: &[Vec<f64>],
        phase: Phase,
        grasp_tool: &Isometry3<f64>,
        params: &PickParams,
    ) -> Option<String> {
        samples.windows(2).find_map(|w| {
            self.motion_contact(
                &w[0],
                &w[1],
                phase,
                grasp_tool,
                params.resolution,
                params.tool_step,
            )
        })
    }

    /// Checks the motion from `a` to `b` every `resolution` rad of joint motion and every
    /// `tool_step` m of tool motion.
    pub fn motion_contact(
        &self,
        a: &[f64],
        b: &[f64],
        phase: Phase,
        grasp_tool: &Isometry3<f64>,
        resolution: f64,
        tool_step: f64,
    ) -> Option<String> {
        let robot = self.checker.robot;
        let dj = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let dt = (robot.arm.fk(a).translation.vector - robot.arm.fk(b).translation.vector).norm();
        let n = ((dj / resolution).max(dt / tool_step).ceil() as usize).max(1);
        (1..=n).find_map(|k| {
            let q = crate::traj::lerp(a, b, k as f64 / n as f64);
            self.contact(&q, phase, grasp_tool)
        })
    }
}

/// The straight approach and lift of one goal pair.
struct Segments {
    /// Pre-grasp → grasp (first: the pre-grasp configuration).
    approach: Vec<Vec<f64>>,
    /// Grasp → lifted.
    lift: Vec<Vec<f64>>,
    /// The tool at the grasp.
    grasp_tool: Isometry3<f64>,
}

/// IK along the approach and the lift of a goal pair, checked for collision.
fn straight_segments(
    robot: &Robot,
    pc: &PlanChecker<'_>,
    grasp_q: &[f64],
    pre_q: &[f64],
    params: &PickParams,
) -> Result<Segments, String> {
    let arm = &robot.arm;
    let approach = straight_line(robot, pre_q, &arm.fk(grasp_q), params.tool_step, 11)
        .map_err(|e| format!("approach: {e}"))?;
    let grasp_reached = approach.last().cloned().unwrap_or_default();
    let grasp_tool = arm.fk(&grasp_reached);
    let lifted = Isometry3::from_parts(
        Translation3::from(grasp_tool.translation.vector + Vector3::z() * params.lift),
        grasp_tool.rotation,
    );
    let lift = straight_line(robot, &grasp_reached, &lifted, params.tool_step, 13)
        .map_err(|e| format!("lift: {e}"))?;
    for (seg, phase, name) in [
        (&approach, Phase::Approach, "approach"),
        (&lift, Phase::Lift, "lift"),
    ] {
        if let Some(c) = pc.path_contact(seg, phase, &grasp_tool, params) {
            return Err(format!("{name} in collision: {c}"));
        }
    }
    Ok(Segments {
        approach,
        lift,
        grasp_tool,
    })
}

#[allow(clippy::too_many_arguments)]
fn plan_one(
    checker: &Checker<'_>,
    id: usize,
    k: usize,
    grasp: &Grasp,
    shape: &Shape,
    first: &Verdict,
    start: &[f64],
    params: &PickParams,
    times: &mut PickTimes,
) -> Result<Plan, Failure> {
    let robot = checker.robot;
    let arm = &robot.arm;
    // Goal states: this grasp's pre-grasp configurations from several IK seeds.
    let mut pairs: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    let t = Instant::now();
    for r in 0..params.goal_states.max(1) as u64 {
        let v = if r == 0 {
            first.clone()
        } else {
            checker.check(id, grasp, shape, k as u64 + 7919 * r)
        };
        if let Verdict::Feasible { q, pregrasp_q, .. } = v {
            if pairs
                .iter()
                .all(|(_, p)| crate::traj::dist(p, &pregrasp_q) > 0.05)
            {
                pairs.push((q, pregrasp_q));
            }
        }
    }
    times.feasibility_ms += t.elapsed().as_secs_f64() * 1e3;

    // Approach and lift, straight in Cartesian space, for every goal pair first: only pairs
    // whose straight segments are clear are offered to RRT-Connect.
    let t = Instant::now();
    let pc = PlanChecker::new(checker, id);
    let mut ready: Vec<Segments> = Vec::new();
    let mut why = String::from("no pre-grasp configuration");
    for (grasp_q, pre_q) in &pairs {
        match straight_segments(robot, &pc, grasp_q, pre_q, params) {
            Ok(mut s) => {
                // Continuous joints: the pre-grasp the short way round from the start, and
                // no 2π jump anywhere along the approach and the lift.
                s.approach[0] = arm.nearest_turn(&s.approach[0], start);
                arm.unwrap_path(&mut s.approach);
                if let Some(last) = s.approach.last().cloned() {
                    if let Some(first) = s.lift.first_mut() {
                        *first = arm.nearest_turn(first, &last);
                    }
                }
                arm.unwrap_path(&mut s.lift);
                ready.push(s)
            }
            Err(e) => why = e,
        }
    }
    times.cartesian_ms += t.elapsed().as_secs_f64() * 1e3;
    if ready.is_empty() {
        return Err((PlanStage::Cartesian, why));
    }

    // The planning bounds: a continuous joint may turn up to one full turn either way from the
    // start (so the start is planned from exactly as given, and a path may go round the long
    // way where the short way is blocked); the others keep their limits.
    let (lower, upper) = plan_bounds(arm, start);
    let t = Instant::now();
    let mut rrt = RrtConnect::new(
        &lower,
        &upper,
        params.resolution,
        validity(robot, &checker.collider, &checker.world),
    )
    .map_err(|e| (PlanStage::Transit, format!("planner set-up: {e}")))?;
    rrt.set_seed(params.seed ^ ((id as u64) << 32 | k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let transit = |e: primgrasp_ompl_sys::SetupError| (PlanStage::Transit, e.to_string());
    rrt.set_start(start).map_err(transit)?;
    for s in &ready {
        rrt.add_goal_state(&s.approach[0]).map_err(transit)?;
    }
    if params.range > 0.0 {
        rrt.set_range(params.range);
    }
    let sol = rrt.solve(params.plan_time, params.simplify_time);
    times.rrt_ms += t.elapsed().as_secs_f64() * 1e3;
    if sol.status != Status::Exact {
        return Err((
            PlanStage::Transit,
            format!(
                "RRT-Connect to the pre-grasp: {:?} after {:.0} ms",
                sol.status,
                params.plan_time * 1e3
            ),
        ));
    }
    let path = sol.path;
    let end = path.last().cloned().unwrap_or_default();
    let Segments {
        approach,
        lift,
        grasp_tool,
    } = ready
        .into_iter()
        .min_by(|a, b| {
            crate::traj::dist(&a.approach[0], &end)
                .total_cmp(&crate::traj::dist(&b.approach[0], &end))
        })
        .ok_or((PlanStage::Transit, "no goal state".to_string()))?;

    // Timing and smoothing of the transit; re-validation.
    let t = Instant::now();
    let dt = 1.0 / params.rate_hz;
    let scale = if params.velocity_scale > 0.0 && params.velocity_scale <= 1.0 {
        params.velocity_scale
    } else {
        return Err((
            PlanStage::Timing,
            format!(
                "velocity_scale = {}: need a factor in (0, 1]",
                params.velocity_scale
            ),
        ));
    };
    let scaled: Vec<f64> = robot.velocity_limits.iter().map(|v| v * scale).collect();
    let v = &scaled;
    let a = &robot.acceleration_limits;
    let reference = time_segments(&path, dt, v, a).ok_or((
        PlanStage::Timing,
        "the planned path: no timing within the joint limits".to_string(),
    ))?;
    let mut delta = params.trust_region;
    let mut transit = None;
    for _ in 0..4 {
        let tq = Instant::now();
        let smoothed_try = smooth(
            &reference,
            dt,
            params.knot_every,
            &lower,
            &upper,
            v,
            a,
            delta,
        );
        times.qp_ms += tq.elapsed().as_secs_f64() * 1e3;
        if let Some(x) = smoothed_try {
            let tv = Instant::now();
            let clear = pc
                .path_contact(&x, Phase::Transit, &grasp_tool, params)
                .is_none();
            times.revalidation_ms += tv.elapsed().as_secs_f64() * 1e3;
            if clear && within_limits(&x, dt, v, a, 1e-6) {
                transit = Some(x);
                break;
            }
        }
        delta /= 2.0;
    }
    let smoothed = transit.is_some();
    let transit = match transit {
        Some(x) => x,
        None => {
            if let Some(c) = pc.path_contact(&reference, Phase::Transit, &grasp_tool, params) {
                return Err((
                    PlanStage::Timing,
                    format!("the planned path fails dense re-validation: {c}"),
                ));
            }
            reference
        }
    };
    let timed = |p: &[Vec<f64>], what: &str| {
        time_path(p, dt, v, a).ok_or_else(|| {
            (
                PlanStage::Timing,
                format!("{what}: no timing within the joint limits"),
            )
        })
    };
    let approach_t = timed(&approach, "approach")?;
    let lift_t = timed(&lift, "lift")?;
    let mut points = transit;
    // The plan starts exactly where the robot is, in its own joint values.
    if let Some(p0) = points.first_mut() {
        if crate::traj::dist(p0, start) > 1e-6 {
            return Err((
                PlanStage::Timing,
                format!(
                    "the smoothed path starts {:.2e} rad from the start",
                    crate::traj::dist(p0, start)
                ),
            ));
        }
        p0.copy_from_slice(start);
    }
    let pregrasp_index = points.len() - 1;
    points.extend(approach_t.into_iter().skip(1));
    let grasp_index = points.len() - 1;
    let hold = points[grasp_index].clone();
    let close_duration = params
        .close_time
        .unwrap_or_else(|| checker.gripper.close_duration(grasp.width));
    let hold_samples = (close_duration / dt).ceil() as usize;
    for _ in 0..hold_samples {
        points.push(hold.clone());
    }
    points.extend(lift_t.into_iter().skip(1));
    let lift_index = points.len() - 1;
    times.smoothing_ms += t.elapsed().as_secs_f64() * 1e3;
    let executed_mu_required = primgrasp_grasp::robustness::mu_required(
        &crate::feasible::grasp_at(grasp, &arm.fk(&points[grasp_index])),
        shape,
        &checker.gripper,
    );
    Ok(Plan {
        dt,
        points,
        pregrasp_index,
        grasp_index,
        close_duration_s: hold_samples as f64 * dt,
        lift_index,
        object_id: id,
        grasp_index_in_object: k,
        grasp: grasp.clone(),
        executed_mu_required,
        tsr: primgrasp_tsr::grasp_tsr(grasp, shape, &checker.params.tsr)
            .map_err(|e| (PlanStage::Cartesian, e.to_string()))?,
        smoothed,
        trust_region: if smoothed { delta } else { 0.0 },
        rrt_waypoints: path.len(),
        rrt_checks: sol.checks,
        velocity_limits: scaled.clone(),
        clearance_m: checker.collider.clearance,
        times: PickTimes::default(),
    })
}

/// Independent re-check of a plan: every point within the position limits, finite-difference
/// velocities and accelerations within the limits, and no contact anywhere along it at
/// `resolution` rad and `tool_step` m, with the phase rules of planning (the fingers may touch
/// the target from the pre-grasp on; the target rides with the tool after the grasp).
/// Returns every problem found (empty: valid).
#[allow(clippy::too_many_arguments)]
pub fn validate(
    checker: &Checker<'_>,
    target: usize,
    points: &[Vec<f64>],
    dt: f64,
    pregrasp_index: usize,
    grasp_index: usize,
    resolution: f64,
    tool_step: f64,
) -> Vec<String> {
    let robot = checker.robot;
    let arm = &robot.arm;
    let mut problems = Vec::new();
    if points.is_empty() || grasp_index >= points.len() || pregrasp_index > grasp_index {
        problems.push(format!(
            "indices: pregrasp_index {pregrasp_index}, grasp_index {grasp_index} with {} points",
            points.len()
        ));
        return problems;
    }
    for (i, q) in points.iter().enumerate() {
        if !arm.within_limits(q, 1e-9) {
            problems.push(format!("points[{i}]: outside the joint limits: {q:?}"));
        }
    }
    let n = arm.dof();
    for (i, w) in points.windows(2).enumerate() {
        for j in 0..n {
            let v = (w[1][j] - w[0][j]).abs() / dt;
            if v > robot.velocity_limits[j] * 1.001 {
                problems.push(format!(
                    "points[{i}..{}]: {} at {v:.3} rad/s > {:.3}",
                    i + 1,
                    robot.joint_names[j],
                    robot.velocity_limits[j]
                ));
            }
        }
    }
    for (i, w) in points.windows(3).enumerate() {
        for j in 0..n {
            let a = (w[2][j] - 2.0 * w[1][j] + w[0][j]).abs() / (dt * dt);
            if a > robot.acceleration_limits[j] * 1.001 {
                problems.push(format!(
                    "points[{}]: {} at {a:.3} rad/s² > {:.3}",
                    i + 1,
                    robot.joint_names[j],
                    robot.acceleration_limits[j]
                ));
            }
        }
    }
    let pc = PlanChecker::new(checker, target);
    let grasp_tool = arm.fk(&points[grasp_index]);
    if let Some(c) = pc.contact(&points[0], Phase::Transit, &grasp_tool) {
        problems.push(format!("points[0]: {c}"));
    }
    for (i, w) in points.windows(2).enumerate() {
        let phase = if i < pregrasp_index {
            Phase::Transit
        } else if i < grasp_index {
            Phase::Approach
        } else if (w[0].iter().zip(&w[1])).all(|(a, b)| a == b) {
            continue;
        } else {
            Phase::Lift
        };
        if let Some(c) = pc.motion_contact(&w[0], &w[1], phase, &grasp_tool, resolution, tool_step)
        {
            problems.push(format!("points[{i}..{}]: {c}", i + 1));
            if problems.len() > 20 {
                break;
            }
        }
    }
    problems
}
