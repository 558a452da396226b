//! Feasibility of grasp candidates.
//!
//! Checks, in order, each ending in a verdict with a reason:
//! 1. `too_wide`: the primitive's extent along the closing axis exceeds the gripper opening Ω
//!    (pinch grasps close over a rim and are exempt);
//! 2. `out_of_reach`: the grasp's tool origin is farther from the shoulder than the arm
//!    reaches (measured by sampling the arm), plus the TSR's own slack;
//! 3. IK into the grasp's TSR, retried from random seeds within a time budget; each solution
//!    is checked for collision at the grasp (the fingers may touch the target: they close on it),
//!    along the fingers' close (they must not meet the table or another object on the way to
//!    the target: `Checker::closing_contact`) and at the pre-grasp, `pregrasp` m back along the approach, reached by IK from the grasp
//!    configuration (nothing may touch there). The first solution that passes both makes the
//!    grasp `feasible`. Otherwise the most frequent failure is the reason: `ik_failed`,
//!    `collision_at_grasp` or `collision_at_pregrasp`, with what touched what.

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use primgrasp_cloud::Cloud;
use primgrasp_grasp::{Grasp, GraspKind, Gripper};
use primgrasp_robot::kin::{Motion, Source};
use primgrasp_robot::{IkOptions, IkSolver, Robot};
use primgrasp_segment::TableScene;
use primgrasp_shape::classify::{Primitive, Shape};
use primgrasp_tsr::{grasp_tsr, Tsr, TsrParams};
use primgrasp_world::{Contact, ObstacleKind, RobotCollider, World, WorldError};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Settings of the feasibility check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeasibilityParams {
    /// Pre-grasp offset back along the approach, m (default 0.10).
    pub pregrasp: f64,
    /// Wall-clock safety net per grasp. The search itself is bounded by `attempts` and
    /// `restarts`, so a seed gives the same verdicts on any machine unless this cuts it short.
    pub budget: Duration,
    /// Most IK solutions tried per grasp.
    pub attempts: usize,
    /// Random restarts per IK solve (40 descents of 40 iterations each, about 1 ms).
    pub restarts: usize,
    /// Depth of the table slab under the support plane, m.
    pub table_thickness: f64,
    /// The grasp TSRs' tolerances.
    pub tsr: TsrParams,
    /// Seed of every random step.
    pub seed: u64,
    /// The distance every robot link keeps from the table and the objects, m, except the
    /// fingers from the target they close on ([`DEFAULT_CLEARANCE_M`]). Self-collision is
    /// checked for contact only.
    pub clearance: f64,
    /// When the nominal grasp pose cannot be used and the first pose found inside the TSR needs
    /// more friction than the nominal (`robustness::mu_required` at the pose reached), up to this
    /// many more feasible poses are sought and the one needing the least is kept (default 4; 0
    /// keeps the first). A TSR's slide and roll move the contact line off the nominal's: a lying
    /// cylinder rolled 30° about its axis, a side grasp turned 30° about a can.
    pub robust_poses: usize,
}

/// How many finger angles [`Checker::closing_contact`] checks between open and closed on the
/// object.
pub const CLOSING_SAMPLES: usize = 4;

/// The default clearance, m: what the independent validator (`primgrasp validate`) checks along
/// the whole motion, so that a plan that passes the planner's sampled checks passes it too.
pub const DEFAULT_CLEARANCE_M: f64 = 0.005;

impl Default for FeasibilityParams {
    fn default() -> Self {
        FeasibilityParams {
            pregrasp: 0.10,
            budget: Duration::from_millis(500),
            attempts: 12,
            restarts: 40,
            table_thickness: 0.05,
            tsr: TsrParams::default(),
            seed: 0,
            clearance: DEFAULT_CLEARANCE_M,
            robust_poses: 4,
        }
    }
}

/// How much more friction than the nominal pose's a pose found inside the TSR may need and still
/// be taken at once ([`FeasibilityParams::robust_poses`]).
pub const ROBUST_MU_TOLERANCE: f64 = 0.01;

/// `grasp` carried rigidly to the tool pose `tool` (a pose inside its TSR): its pose, g_p, g'_p,
/// g1 and g2 move with the tool.
pub fn grasp_at(grasp: &Grasp, tool: &Isometry3<f64>) -> Grasp {
    let delta = tool * grasp.base_from_tool.inverse();
    Grasp {
        base_from_tool: *tool,
        g_p: delta * grasp.g_p,
        g_p_prime: delta * grasp.g_p_prime,
        g1: delta * grasp.g1,
        g2: delta * grasp.g2,
        ..grasp.clone()
    }
}

/// Why a grasp was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Reason {
    /// Wider than the gripper opens.
    TooWide,
    /// Beyond the arm's reach.
    OutOfReach,
    /// No IK solution in the budget (at the grasp or the pre-grasp).
    IkFailed,
    /// Every solution found collides at the grasp.
    CollisionAtGrasp,
    /// Every solution found collides at the pre-grasp.
    CollisionAtPregrasp,
}

impl Reason {
    /// The JSON code.
    pub fn code(self) -> &'static str {
        match self {
            Reason::TooWide => "too_wide",
            Reason::OutOfReach => "out_of_reach",
            Reason::IkFailed => "ik_failed",
            Reason::CollisionAtGrasp => "collision_at_grasp",
            Reason::CollisionAtPregrasp => "collision_at_pregrasp",
        }
    }
}

/// The verdict on one grasp.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Reachable and collision-free at the grasp and the pre-grasp.
    Feasible {
        /// The grasp configuration (planning joints, URDF order).
        q: Vec<f64>,
        /// The pre-grasp configuration.
        pregrasp_q: Vec<f64>,
        /// The tool pose reached (inside the grasp's TSR).
        tool: Isometry3<f64>,
        /// The friction the grasp needs at that pose (`robustness::mu_required` of the grasp
        /// carried there, [`grasp_at`]; at the nominal pose, the grasp's own; infinite: it
        /// cannot hold).
        mu_required: f64,
        /// Time spent, ms.
        ms: f64,
    },
    /// Rejected.
    Rejected {
        /// Why.
        reason: Reason,
        /// What exactly: figures, or what touched what.
        detail: String,
        /// The obstacle class involved in a collision: `table`, `object`, `target` or `self`.
        with: Option<&'static str>,
        /// Time spent, ms.
        ms: f64,
    },
}

impl Verdict {
    /// Whether feasible.
    pub fn is_feasible(&self) -> bool {
        matches!(self, Verdict::Feasible { .. })
    }
    /// The reason, if rejected.
    pub fn reason(&self) -> Option<Reason> {
        match self {
            Verdict::Rejected { reason, .. } => Some(*reason),
            _ => None,
        }
    }
}

/// The collision world of a segmented scene: the table slab over the plane inliers' hull, and
/// each object's points extended down to the table.
pub fn scene_world(
    cloud: &Cloud,
    scene: &TableScene,
    table_thickness: f64,
) -> Result<World, WorldError> {
    let mut w = World::default();
    let inliers: Vec<Point3<f64>> = scene
        .plane_inliers
        .iter()
        .filter_map(|&i| cloud.points.get(i as usize))
        .map(|p| scene.base_from_camera * primgrasp_cloud::frames::p64(p))
        .collect();
    w.add_table(
        &scene.plane.normal,
        scene.plane.d,
        &inliers,
        table_thickness,
    )?;
    for o in &scene.objects {
        w.add_object(o.id, &o.raw_points, &scene.plane.normal, scene.plane.d)?;
    }
    Ok(w)
}

/// The primitive's width across the grasp's closing axis, when the fingers must span it.
fn span(shape: &Shape, grasp: &Grasp) -> Option<f64> {
    match (&shape.primitive, grasp.kind) {
        (_, GraspKind::Pinch) => None,
        (Primitive::Sphere(s), _) => Some(2.0 * s.radius),
        (Primitive::Cylinder { cylinder, .. }, _) => Some(2.0 * cylinder.radius),
        (Primitive::Box { extents, .. }, _) => Some(extents.x),
    }
}

/// Checks grasps of one scene against one robot.
pub struct Checker<'a> {
    /// The robot.
    pub robot: &'a Robot,
    /// Its collision shapes.
    pub collider: RobotCollider,
    /// The scene's obstacles.
    pub world: World,
    /// Settings.
    pub params: FeasibilityParams,
    /// The gripper (Ω).
    pub gripper: Gripper,
    /// The shoulder (the first joint origin that moves the tool off the base axis), base frame.
    pub shoulder: Point3<f64>,
    /// Largest shoulder–tool distance over sampled configurations, m.
    pub reach: f64,
    /// Finger links (the links that ride with a finger, `Tree::fingers`), which may touch the
    /// target at the grasp.
    pub fingers: Vec<usize>,
    /// The fingers' own links (the proximal phalanges), which close.
    pub finger_roots: Vec<usize>,
}

impl<'a> Checker<'a> {
    /// A checker; samples the arm's reach once (20,000 configurations, seeded).
    pub fn new(
        robot: &'a Robot,
        world: World,
        gripper: Gripper,
        params: FeasibilityParams,
    ) -> Self {
        let collider = RobotCollider::new(robot).with_clearance(params.clearance);
        let arm = &robot.arm;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(params.seed);
        // The shoulder: the second planning joint's origin (the first sits on the base axis).
        let mut poses = Vec::new();
        let q0 = arm.mid();
        robot.tree.link_poses(&q0, &mut poses);
        let joint_link = |i: usize| {
            robot
                .tree
                .links
                .iter()
                .position(|l| l.source == Source::Planned(i) && l.motion != Motion::Fixed)
        };
        let shoulder_link = joint_link(1.min(arm.dof() - 1)).unwrap_or(0);
        let mut reach: f64 = 0.0;
        // The first joint turns shoulder and tool together about the base axis, so the
        // shoulder–tool distance does not depend on it: sample with it held at its mid value,
        // where the shoulder is `poses[shoulder_link]` (q0 = mid), and only the tool moves.
        let mut shoulder = Point3::from(poses[shoulder_link].translation.vector);
        let mut q = q0.clone();
        for _ in 0..20_000 {
            for (i, v) in q.iter_mut().enumerate().skip(1) {
                *v = rng.random_range(arm.lower[i]..=arm.upper[i]);
            }
            let t = Point3::from(arm.fk(&q).translation.vector);
            reach = reach.max((t - shoulder).norm());
        }
        // Joint 1 turns the shoulder about the base axis; its centre line is what matters.
        shoulder.x = 0.0;
        shoulder.y = 0.0;
        // The fingers (proximal phalanges) and every link that rides with one.
        let (finger_roots, owner) = robot.tree.fingers();
        let fingers = (0..owner.len()).filter(|&i| owner[i].is_some()).collect();
        Checker {
            robot,
            collider,
            world,
            params,
            gripper,
            shoulder,
            reach,
            fingers,
            finger_roots,
        }
    }

    /// The first contact at configuration `q`; with `target`, its contacts with the fingers are allowed.
    pub fn contact_at(&self, q: &[f64], target: Option<usize>) -> Option<Contact> {
        let mut poses = Vec::with_capacity(self.robot.tree.links.len());
        self.robot.tree.link_poses(q, &mut poses);
        let fingers = &self.fingers;
        let allowed = |link: usize, o: ObstacleKind| match (target, o) {
            (Some(t), ObstacleKind::Object(i)) => i == t && fingers.contains(&link),
            _ => false,
        };
        self.collider.first_contact(&poses, &self.world, &allowed)
    }

    /// The first obstacle a finger meets as the fingers close at configuration `q`, from open
    /// to where they meet an object `width` wide ([`Gripper::angle_at_gap`]), checked at
    /// [`CLOSING_SAMPLES`] even steps of that angle: the table under a hand tilted within its
    /// TSR, or a neighbouring object. The fingers may touch the target, the other links do not
    /// move, and only contact counts, not the clearance.
    pub fn closing_contact(&self, q: &[f64], target: usize, width: f64) -> Option<Contact> {
        let tree = &self.robot.tree;
        let roots = &self.finger_roots;
        let close = self.gripper.angle_at_gap(width);
        let fingers = &self.fingers;
        let allowed = |link: usize, o: ObstacleKind| {
            !fingers.contains(&link) || o == ObstacleKind::Object(target)
        };
        let mut poses = Vec::with_capacity(tree.links.len());
        let mut angles = vec![0.0; roots.len()];
        (1..=CLOSING_SAMPLES).find_map(|k| {
            angles.fill(close * k as f64 / CLOSING_SAMPLES as f64);
            tree.link_poses_with_fingers(q, roots, &angles, &mut poses);
            match self.collider.first_contact(&poses, &self.world, &allowed) {
                Some(c @ Contact::World { .. }) => Some(c),
                _ => None,
            }
        })
    }

    /// The verdict on `grasp` of object `object_id`, whose analysed shape is `shape`.
    pub fn check(
        &self,
        object_id: usize,
        grasp: &Grasp,
        shape: &Shape,
        grasp_index: u64,
    ) -> Verdict {
        let start = Instant::now();
        let ms = |s: Instant| s.elapsed().as_secs_f64() * 1e3;
        let reject = |reason, detail: String, with| Verdict::Rejected {
            reason,
            detail,
            with,
            ms: ms(start),
        };
        if let Some(w) = span(shape, grasp) {
            if w > self.gripper.opening {
                return reject(
                    Reason::TooWide,
                    format!(
                        "{:.3} m across the closing axis; the gripper opens {:.3} m",
                        w, self.gripper.opening
                    ),
                    None,
                );
            }
        }
        let tsr = match grasp_tsr(grasp, shape, &self.params.tsr) {
            Ok(t) => t,
            Err(e) => return reject(Reason::IkFailed, format!("no TSR: {e}"), None),
        };
        let p = Point3::from(grasp.base_from_tool.translation.vector);
        let dist = (p - self.shoulder).norm();
        let slack = tsr_slack(&tsr);
        if dist - slack > self.reach {
            return reject(
                Reason::OutOfReach,
                format!(
                    "tool origin ({:.3}, {:.3}, {:.3}) is {dist:.3} m from the shoulder; the arm reaches {:.3} m",
                    p.x, p.y, p.z, self.reach
                ),
                None,
            );
        }
        let seed =
            self.params.seed ^ (object_id as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ grasp_index;
        let mut ik = IkSolver::new(
            &self.robot.arm,
            IkOptions {
                budget: self.params.budget,
                max_attempts: self.params.restarts.max(1),
                seed,
                ..IkOptions::default()
            },
        );
        let mut pre_ik = IkSolver::new(
            &self.robot.arm,
            IkOptions {
                budget: self.params.budget,
                max_attempts: self.params.restarts.max(1),
                seed: seed ^ 1,
                ..IkOptions::default()
            },
        );
        let mut failures: BTreeMap<Reason, (usize, String, Option<&'static str>)> = BTreeMap::new();
        let mut note = |r: Reason, d: String, w: Option<&'static str>| {
            let e = failures.entry(r).or_insert((0, d, w));
            e.0 += 1;
        };
        let mut from = self.robot.arm.mid();
        let mut found = 0;
        // The least demanding pose found so far off the nominal, and how many were weighed.
        let mut best: Option<Verdict> = None;
        let mut weighed = 0;
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 2);
        // Where the nominal pose reaches the target but stands within the clearance of it (the
        // palm over a noisy top), the nominal pose backed off along the approach, half and all
        // of the TSR's depth tolerance, comes next: centred and square, where the region's
        // other poses slide along it or tilt.
        // IK to them starts from the nominal pose's solution.
        let mut retreats: Vec<Isometry3<f64>> = Vec::new();
        let mut nominal_q: Vec<f64> = Vec::new();
        for attempt in 0..self.params.attempts {
            let left = self.params.budget.saturating_sub(start.elapsed());
            if left.is_zero() {
                break;
            }
            ik.options.budget = left;
            pre_ik.options.budget = left;
            ik.options.max_attempts = self.params.restarts.max(1);
            // Alternate: the nominal pose first, then IK into the region (minimising the TSR
            // distance, which finds the region fastest but lands on its bounds), then IK to a
            // pose sampled inside it (which spreads the solutions over the region).
            let solved = match (retreats.pop(), attempt % 2) {
                (Some(target), _) => {
                    ik.options.max_attempts = (self.params.restarts / 4).max(1);
                    ik.solve(&target, &nominal_q)
                }
                (None, 0) => {
                    let target = if attempt == 0 {
                        tsr.nominal()
                    } else {
                        tsr.sample(&mut rng)
                    };
                    ik.options.max_attempts = (self.params.restarts / 4).max(1);
                    ik.solve(&target, &from)
                }
                (None, _) => ik.solve_projected(|t| tsr.nearest(t, 1.0).1, &from),
            };
            let q = match solved {
                Ok(q) => q,
                Err(_) => {
                    from = ik.random_config();
                    continue;
                }
            };
            found += 1;
            from = ik.random_config();
            if let Some(c) = self.contact_at(&q, Some(object_id)) {
                let with = classify(&c, object_id);
                if attempt == 0 && with == "target" {
                    let nominal = tsr.nominal();
                    // As far back as the region lets the tool go (less than `depth` where
                    // the fingertips must stay past a box's face edge).
                    let d = -tsr.bounds[2][0];
                    // Popped from the end: the nearer retreat first.
                    retreats = [d, d / 2.0]
                        .into_iter()
                        .filter(|&back| back > 0.0)
                        .map(|back| nominal * Translation3::from(Vector3::new(0.0, 0.0, -back)))
                        .collect();
                    nominal_q = q.clone();
                }
                note(
                    Reason::CollisionAtGrasp,
                    format!("at the grasp: {c}"),
                    Some(with),
                );
                continue;
            }
            if let Some(c) = self.closing_contact(&q, object_id, grasp.width) {
                let with = classify(&c, object_id);
                note(
                    Reason::CollisionAtGrasp,
                    format!("closing the fingers: {c}"),
                    Some(with),
                );
                continue;
            }
            let tool = self.robot.arm.fk(&q);
            let pre = tool * Translation3::from(Vector3::new(0.0, 0.0, -self.params.pregrasp));
            let pre_q = match pre_ik.solve(&pre, &q) {
                Ok(v) => v,
                Err(_) => {
                    note(
                        Reason::IkFailed,
                        format!(
                            "no IK solution at the pre-grasp, {:.2} m back",
                            self.params.pregrasp
                        ),
                        None,
                    );
                    continue;
                }
            };
            if let Some(c) = self.contact_at(&pre_q, None) {
                let with = classify(&c, object_id);
                note(
                    Reason::CollisionAtPregrasp,
                    format!("at the pre-grasp: {c}"),
                    Some(with),
                );
                continue;
            }
            // The nominal pose's need is the grasp's own, scored when it was generated.
            let mu = if attempt == 0 {
                grasp.mu_required
            } else {
                primgrasp_grasp::robustness::mu_required(
                    &grasp_at(grasp, &tool),
                    shape,
                    &self.gripper,
                )
            };
            let verdict = Verdict::Feasible {
                q,
                pregrasp_q: pre_q,
                tool,
                mu_required: mu,
                ms: ms(start),
            };
            // The nominal pose, or one needing no more friction than it (within
            // `ROBUST_MU_TOLERANCE`: a can's side grasp turned about its axis): take it.
            if attempt == 0
                || mu <= grasp.mu_required + ROBUST_MU_TOLERANCE
                || self.params.robust_poses == 0
            {
                return verdict;
            }
            let better = match &best {
                Some(Verdict::Feasible { mu_required, .. }) => mu < *mu_required,
                _ => true,
            };
            if better {
                best = Some(verdict);
            }
            weighed += 1;
            if weighed > self.params.robust_poses {
                break;
            }
        }
        if let Some(mut v) = best {
            if let Verdict::Feasible { ms: spent, .. } = &mut v {
                *spent = ms(start);
            }
            return v;
        }
        if found == 0 {
            return reject(
                Reason::IkFailed,
                format!(
                    "no configuration with the tool inside the grasp's TSR in {} IK solves of {} restarts each",
                    self.params.attempts, self.params.restarts
                ),
                None,
            );
        }
        // The most frequent failure (ties: the earlier stage).
        let (reason, (n, detail, with)) = failures
            .into_iter()
            .max_by(|a, b| a.1 .0.cmp(&b.1 .0).then(b.0.cmp(&a.0)))
            .unwrap_or((
                Reason::IkFailed,
                (0, String::from("no solution checked"), None),
            ));
        reject(
            reason,
            format!("{detail} ({n} of {found} IK solutions)"),
            with,
        )
    }
}

/// `table`, `object`, `target` or `self`.
fn classify(c: &Contact, target: usize) -> &'static str {
    match c {
        Contact::SelfCollision { .. } => "self",
        Contact::World {
            obstacle: ObstacleKind::Table,
            ..
        }
        | Contact::Near {
            obstacle: ObstacleKind::Table,
            ..
        } => "table",
        Contact::World {
            obstacle: ObstacleKind::Object(i),
            ..
        }
        | Contact::Near {
            obstacle: ObstacleKind::Object(i),
            ..
        } if *i == target => "target",
        Contact::World { .. } | Contact::Near { .. } => "object",
    }
}

/// How far the TSR lets the tool origin move from its nominal pose, m.
fn tsr_slack(t: &Tsr) -> f64 {
    let b = &t.bounds;
    let xyz = (0..3)
        .map(|k| b[k][0].abs().max(b[k][1].abs()).powi(2))
        .sum::<f64>()
        .sqrt();
    let arm = t.tsr_from_tool.translation.vector.norm();
    let ang = (3..6)
        .map(|k| (b[k][1] - b[k][0]).min(std::f64::consts::TAU))
        .fold(0.0, f64::max)
        .min(std::f64::consts::PI);
    xyz + arm * ang
}
