//! The independent plan validator behind `primgrasp validate`: it shares no checking code with
//! the planner (`primgrasp_plan`'s `Checker` and `PlanChecker`).
//!
//! - **Kinematics**: its own FK, through k's chain of the URDF (`Robot::k_chain`), not the
//!   planner's fast tree; the joint limits straight from the URDF's `<limit>` elements.
//! - **Geometry**: every link as the convex hull of Kinova's own link mesh (`robot.toml [sim]
//!   hulls`; the URDF's collision primitives where a link has none), against the scene's table
//!   and object hulls, by parry's exact distance query.
//! - **Continuous time**: between two samples the controller moves the joints along the straight
//!   line in joint space. A point of link `i` then moves at most
//!   λᵢ = Σⱼ Rᵢⱼ |Δqⱼ| over the revolute joints j above it, where Rᵢⱼ bounds the point's distance
//!   from joint j's axis in every configuration (the sum of the fixed joint offsets from j down to
//!   the link, plus the link hull's radius). With clearances d_a and d_b at the two ends, every
//!   point of the link stays at least (d_a + d_b − λᵢ) / 2 from the obstacle along the whole
//!   segment (Schwarzer, Saha & Latombe, IEEE T-RO 2005). A segment whose bound falls below the
//!   margin is bisected, up to [`MAX_DEPTH`] times, before it is reported.
//!
//! What may touch what: before the pre-grasp every link keeps the margin from the table and every
//! object; from the pre-grasp on, the hand and fingers may close on the target (the grasp is
//! meant to touch it), and after the grasp the target moves with the hand, so its perceived hull
//! no longer stands where it was seen and is left out. Links no planning joint moves (the base
//! on its mount) are not the plan's to keep clear. Self-collision is not checked here.

use nalgebra::Isometry3;
use parry3d_f64::shape::SharedShape;
use primgrasp_robot::Robot;
use primgrasp_world::convert::pose_to_parry;
use primgrasp_world::{ObstacleKind, World};
use serde::Serialize;

/// Bisections of a segment before its continuous-time bound is given up on.
pub const MAX_DEPTH: usize = 12;

/// The default safety margin, m: every link of a valid plan keeps at least this from the table
/// and the objects it must not touch, along the whole motion.
pub const DEFAULT_MARGIN_M: f64 = 0.005;

/// Where the plan comes nearest an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Clearance {
    /// The distance, m.
    pub distance_m: f64,
    /// The sample (or, for a bound between samples, the first sample of the segment).
    pub index: usize,
    /// The link.
    pub link: String,
    /// `table` or `object N`.
    pub obstacle: String,
}

/// What the independent validator found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValidationReport {
    /// Every problem, one sentence each (empty: valid).
    pub problems: Vec<String>,
    /// The safety margin checked, m.
    pub margin_m: f64,
    /// The least clearance at any sample (None: nothing to measure against).
    pub min_clearance: Option<Clearance>,
    /// The least clearance guaranteed along the whole motion, samples and the motion between
    /// them included, m (the continuous-time bound; at most `min_clearance`).
    pub guaranteed_clearance_m: Option<f64>,
    /// Distance queries made.
    pub queries: usize,
}

/// One body's distance to the nearest obstacle it must keep clear of, and that obstacle's
/// index in the world (None: nothing to keep clear of).
type Near = (f64, Option<usize>);

struct Body {
    /// URDF link name.
    name: String,
    shape: SharedShape,
    /// Shape pose in the link frame.
    origin: Isometry3<f64>,
    /// In the hand (the tool link's parent and everything below it).
    hand: bool,
    /// For each planning joint, the bound Rᵢⱼ (0: the joint does not move this link).
    reach: Vec<f64>,
}

/// The validator's own model of a robot: k's chain, and a hull per link.
pub struct Validator<'a> {
    robot: &'a Robot,
    chain: k::Chain<f64>,
    bodies: Vec<Body>,
    /// Planning joints that are not continuous: their URDF limits.
    limits: Vec<Option<(f64, f64)>>,
}

impl<'a> Validator<'a> {
    /// The model of `robot`, with its link hulls when `robot.toml` names them.
    pub fn new(robot: &'a Robot) -> anyhow::Result<Self> {
        let hulls = primgrasp_sim::LinkHulls::load(robot).map_err(|e| anyhow::anyhow!("{e}"))?;
        let chain = robot.k_chain();
        let tree = &robot.tree;
        let hand_root = tree.links[robot.tip].parent.unwrap_or(robot.tip);
        let in_hand = |mut i: usize| loop {
            if i == hand_root {
                return true;
            }
            match tree.links[i].parent {
                Some(p) => i = p,
                None => return false,
            }
        };
        let mut bodies = Vec::new();
        for (i, l) in tree.links.iter().enumerate() {
            let shapes = primgrasp_sim::link_shapes(robot, &hulls, i);
            for (origin, shape) in shapes {
                let radius = {
                    let aabb = shape.compute_aabb(&pose_to_parry(&origin));
                    let (lo, hi) = (aabb.mins, aabb.maxs);
                    let corner = |x: f64, y: f64, z: f64| (x * x + y * y + z * z).sqrt();
                    let mut r: f64 = 0.0;
                    for x in [lo.x, hi.x] {
                        for y in [lo.y, hi.y] {
                            for z in [lo.z, hi.z] {
                                r = r.max(corner(x, y, z));
                            }
                        }
                    }
                    r
                };
                let reach = joint_reach(robot, &chain, &l.name, radius)?;
                if reach.iter().all(|r| *r == 0.0) {
                    // No planning joint moves it (the base on its mount): where it stands is
                    // the scene's setting, not the plan's.
                    continue;
                }
                bodies.push(Body {
                    name: l.name.clone(),
                    shape,
                    origin,
                    hand: in_hand(i),
                    reach,
                });
            }
        }
        let limits = robot
            .joint_names
            .iter()
            .map(|n| {
                robot
                    .urdf
                    .joints
                    .iter()
                    .find(|j| &j.name == n)
                    .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Continuous))
                    .map(|j| (j.limit.lower, j.limit.upper))
            })
            .collect();
        Ok(Validator {
            robot,
            chain,
            bodies,
            limits,
        })
    }

    /// Every link body's pose in the robot's base frame at planning configuration `q`, by k.
    fn poses(&self, q: &[f64]) -> anyhow::Result<Vec<Isometry3<f64>>> {
        let r = self.robot;
        for (name, v) in r.joint_names.iter().zip(q) {
            self.chain
                .find(name)
                .ok_or_else(|| anyhow::anyhow!("the URDF has no joint {name:?}"))?
                .set_joint_position_unchecked(*v);
        }
        for (name, v) in &r.config.robot.held {
            if let Some(n) = self.chain.find(name) {
                n.set_joint_position_unchecked(*v);
            }
        }
        self.chain.update_transforms();
        let base = self
            .chain
            .find_link(&r.config.robot.base_link)
            .and_then(|n| n.world_transform())
            .ok_or_else(|| anyhow::anyhow!("the URDF has no base link"))?
            .inverse();
        self.bodies
            .iter()
            .map(|b| {
                self.chain
                    .find_link(&b.name)
                    .and_then(|n| n.world_transform())
                    .map(|t| base * t * b.origin)
                    .ok_or_else(|| anyhow::anyhow!("the URDF has no link {:?}", b.name))
            })
            .collect()
    }

    /// Checks a plan against `world` (its table and object hulls): joint limits, velocity and
    /// acceleration limits, and clearance ≥ `margin_m` along the whole motion. `target` is the
    /// picked object's id; samples from `pregrasp_index` on may bring the hand to it, and from
    /// `grasp_index` on it travels with the hand.
    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    pub fn check(
        &self,
        world: &World,
        target: usize,
        points: &[Vec<f64>],
        dt: f64,
        pregrasp_index: usize,
        grasp_index: usize,
        margin_m: f64,
    ) -> anyhow::Result<ValidationReport> {
        let r = self.robot;
        let n = r.joint_names.len();
        let mut report = ValidationReport {
            problems: Vec::new(),
            margin_m,
            min_clearance: None,
            guaranteed_clearance_m: None,
            queries: 0,
        };
        if points.len() < 2 || grasp_index >= points.len() || pregrasp_index > grasp_index {
            report.problems.push(format!(
                "indices: pregrasp_index {pregrasp_index}, grasp_index {grasp_index} with {} points",
                points.len()
            ));
            return Ok(report);
        }
        if let Some((i, q)) = points
            .iter()
            .enumerate()
            .find(|(_, q)| q.len() != n || q.iter().any(|x| !x.is_finite()))
        {
            report.problems.push(format!(
                "points[{i}]: need {n} finite joint values, got {}",
                q.len()
            ));
            return Ok(report);
        }
        for (i, q) in points.iter().enumerate() {
            for (j, lim) in self.limits.iter().enumerate() {
                if let Some((lo, hi)) = lim {
                    if q[j] < lo - 1e-9 || q[j] > hi + 1e-9 {
                        report.problems.push(format!(
                            "points[{i}]: {} = {:.4} rad is outside the URDF's [{lo:.4}, {hi:.4}]",
                            r.joint_names[j], q[j]
                        ));
                    }
                }
            }
        }
        for (i, w) in points.windows(2).enumerate() {
            for j in 0..n {
                let v = (w[1][j] - w[0][j]).abs() / dt;
                if v > r.velocity_limits[j] * 1.001 {
                    report.problems.push(format!(
                        "points[{i}..{}]: {} moves at {v:.3} rad/s, over its limit {:.3} rad/s",
                        i + 1,
                        r.joint_names[j],
                        r.velocity_limits[j]
                    ));
                }
            }
        }
        for (i, w) in points.windows(3).enumerate() {
            for j in 0..n {
                let a = (w[2][j] - 2.0 * w[1][j] + w[0][j]).abs() / (dt * dt);
                if a > r.acceleration_limits[j] * 1.001 {
                    report.problems.push(format!(
                        "points[{}]: {} accelerates at {a:.3} rad/s², over its limit {:.3} rad/s²",
                        i + 1,
                        r.joint_names[j],
                        r.acceleration_limits[j]
                    ));
                }
            }
        }
        // Clearance at every sample, then the motion between samples.
        let phase = |i: usize| {
            if i < pregrasp_index {
                0
            } else if i < grasp_index {
                1
            } else {
                2
            }
        };
        let mut at = Vec::with_capacity(points.len());
        for (i, q) in points.iter().enumerate() {
            let d = self.distances(world, target, q, phase(i), &mut report.queries)?;
            for (k, (dist, obstacle)) in d.iter().enumerate() {
                if let Some(o) = *obstacle {
                    if report
                        .min_clearance
                        .as_ref()
                        .is_none_or(|c| *dist < c.distance_m)
                    {
                        report.min_clearance = Some(Clearance {
                            distance_m: *dist,
                            index: i,
                            link: self.bodies[k].name.clone(),
                            obstacle: world.obstacles[o].name(),
                        });
                    }
                }
            }
            at.push(d);
        }
        let mut guaranteed = f64::INFINITY;
        for i in 0..points.len() - 1 {
            // A segment is judged in the stricter of its two ends' phases.
            let ph = phase(i).min(phase(i + 1));
            let stricter;
            let (da, db): (&[Near], &[Near]) = if phase(i) == phase(i + 1) {
                (&at[i], &at[i + 1])
            } else {
                stricter = (
                    self.distances(world, target, &points[i], ph, &mut report.queries)?,
                    self.distances(world, target, &points[i + 1], ph, &mut report.queries)?,
                );
                (&stricter.0, &stricter.1)
            };
            let g = self.segment(
                world,
                target,
                ph,
                (&points[i], da),
                (&points[i + 1], db),
                margin_m,
                0,
                &mut report.queries,
            )?;
            if let Some((k, g)) = g {
                guaranteed = guaranteed.min(g);
                if g < margin_m {
                    let what = da[k]
                        .1
                        .or(db[k].1)
                        .map_or_else(String::new, |o| world.obstacles[o].name());
                    let sampled = da[k].0.min(db[k].0);
                    // A sample already inside the margin is a measured distance; otherwise the
                    // bound between the samples (after bisection) is what falls short.
                    let how = if sampled < margin_m {
                        format!("comes within {:.1} mm", sampled.max(0.0) * 1e3)
                    } else {
                        format!(
                            "may come within {:.1} mm between the samples",
                            g.max(0.0) * 1e3
                        )
                    };
                    report.problems.push(format!(
                        "points[{i}..{}] ({}): {} {how} of the {what} (margin {:.1} mm)",
                        i + 1,
                        ["transit", "approach", "lift"][ph as usize],
                        self.bodies[k].name,
                        margin_m * 1e3
                    ));
                }
            }
        }
        report.guaranteed_clearance_m = guaranteed.is_finite().then_some(guaranteed);
        Ok(report)
    }

    /// Each body's distance to the nearest obstacle it must keep clear of in `phase` (0 transit,
    /// 1 approach, 2 after the grasp), with that obstacle's name.
    fn distances(
        &self,
        world: &World,
        target: usize,
        q: &[f64],
        phase: u8,
        queries: &mut usize,
    ) -> anyhow::Result<Vec<Near>> {
        let poses = self.poses(q)?;
        let mut out = Vec::with_capacity(self.bodies.len());
        for (b, pose) in self.bodies.iter().zip(&poses) {
            let pb = pose_to_parry(pose);
            let mut best = (f64::INFINITY, None);
            for (oi, o) in world.obstacles.iter().enumerate() {
                let skip = match o.kind {
                    ObstacleKind::Table => false,
                    ObstacleKind::Object(id) if id == target => {
                        phase == 2 || (phase == 1 && b.hand)
                    }
                    ObstacleKind::Object(_) => false,
                };
                if skip {
                    continue;
                }
                *queries += 1;
                let d = parry3d_f64::query::distance(&pb, &*b.shape, &o.pose, &*o.shape)
                    .map_err(|_| {
                        anyhow::anyhow!("parry cannot measure {} to {}", b.name, o.name())
                    })?
                    .distance;
                if d < best.0 {
                    best = (d, Some(oi));
                }
            }
            out.push(best);
        }
        Ok(out)
    }

    /// The least clearance guaranteed over the straight joint-space segment a → b, and the body
    /// it belongs to; bisected while the bound is below `margin` and depth allows.
    #[allow(clippy::too_many_arguments)]
    fn segment(
        &self,
        world: &World,
        target: usize,
        phase: u8,
        a: (&[f64], &[Near]),
        b: (&[f64], &[Near]),
        margin: f64,
        depth: usize,
        queries: &mut usize,
    ) -> anyhow::Result<Option<(usize, f64)>> {
        let mut worst: Option<(usize, f64)> = None;
        for (k, body) in self.bodies.iter().enumerate() {
            let (da, db) = (a.1[k].0, b.1[k].0);
            if !da.is_finite() || !db.is_finite() {
                continue;
            }
            let lambda: f64 = body
                .reach
                .iter()
                .zip(a.0.iter().zip(b.0))
                .map(|(r, (x, y))| r * (y - x).abs())
                .sum();
            let g = if lambda <= (da - db).abs() {
                da.min(db)
            } else {
                (da + db - lambda) / 2.0
            };
            if worst.is_none_or(|w| g < w.1) {
                worst = Some((k, g));
            }
        }
        match worst {
            Some((_, g))
                if g < margin
                    && depth < MAX_DEPTH
                    && a.1.iter().zip(b.1).all(|(x, y)| x.0.min(y.0) >= margin) =>
            {
                let mid: Vec<f64> = a.0.iter().zip(b.0).map(|(x, y)| (x + y) / 2.0).collect();
                let dm = self.distances(world, target, &mid, phase, queries)?;
                let left = self.segment(
                    world,
                    target,
                    phase,
                    a,
                    (&mid, &dm),
                    margin,
                    depth + 1,
                    queries,
                )?;
                let right = self.segment(
                    world,
                    target,
                    phase,
                    (&mid, &dm),
                    b,
                    margin,
                    depth + 1,
                    queries,
                )?;
                Ok(match (left, right) {
                    (Some(l), Some(r)) => Some(if l.1 <= r.1 { l } else { r }),
                    (l, r) => l.or(r),
                })
            }
            w => Ok(w),
        }
    }
}

/// For each planning joint of `robot`, how far from that joint's axis any point of link
/// `link` (a body of radius `radius` about the link frame's origin) can be, in every
/// configuration: the link's radius plus the lengths of the fixed joint offsets from that joint
/// down to the link (0 for joints that do not move the link).
fn joint_reach(
    robot: &Robot,
    chain: &k::Chain<f64>,
    link: &str,
    radius: f64,
) -> anyhow::Result<Vec<f64>> {
    let mut reach = vec![0.0; robot.joint_names.len()];
    let node = chain
        .find_link(link)
        .ok_or_else(|| anyhow::anyhow!("the URDF has no link {link:?}"))?;
    // From the link's own joint up to the root: the offset sum grows as the joints recede.
    let mut offsets = radius;
    let mut cur = Some(node.clone());
    while let Some(n) = cur {
        let (name, revolute, linear, t) = {
            let j = n.joint();
            (
                j.name.clone(),
                matches!(j.joint_type, k::JointType::Rotational { .. }),
                matches!(j.joint_type, k::JointType::Linear { .. }),
                j.origin().translation.vector.norm(),
            )
        };
        if let Some(idx) = robot.joint_names.iter().position(|x| *x == name) {
            // A revolute joint moves the link's points by at most (distance from its axis) × Δq;
            // a prismatic one by Δq.
            reach[idx] = if revolute {
                offsets
            } else if linear {
                1.0
            } else {
                0.0
            };
        }
        offsets += t;
        cur = n.parent();
    }
    Ok(reach)
}

/// A plan file checked by the independent validator against the world perceived in `input`'s
/// cloud (detected here, as `pick` would).
pub fn validate_file(
    input: &crate::pickcmd::PickInput,
    f: &crate::pickcmd::PlanFile,
    margin_m: f64,
) -> anyhow::Result<ValidationReport> {
    let world = crate::pickcmd::perceived_world(input)?;
    Validator::new(&input.robot)?.check(
        &world,
        f.object_id,
        &f.points,
        f.dt,
        f.pregrasp_index,
        f.grasp_index,
        margin_m,
    )
}

/// A plan just made by `pick`, checked against the world of the scene `pick` detected
/// (`PickOutcome::scene`), without detecting again.
pub fn validate_plan(
    input: &crate::pickcmd::PickInput,
    scene: &primgrasp_segment::TableScene,
    plan: &primgrasp_plan::Plan,
    margin_m: f64,
) -> anyhow::Result<ValidationReport> {
    let world = crate::pickcmd::collision_world(input, scene)?;
    Validator::new(&input.robot)?.check(
        &world,
        plan.object_id,
        &plan.points,
        plan.dt,
        plan.pregrasp_index,
        plan.grasp_index,
        margin_m,
    )
}
