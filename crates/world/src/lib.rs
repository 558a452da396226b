//! The collision world: what the robot must not touch, as parry3d shapes.
//!
//! - the table: a slab under the support plane, spanning the convex hull of its inliers
//!   (`thickness` deep);
//! - each object: the convex hull of its points together with their projections onto the
//!   table, which covers the unseen back and underside;
//! - the robot: its links' collision primitives at a configuration.
//!
//! `convert` is the one module where nalgebra meets parry3d's glam types.
#![deny(missing_docs)]

pub mod convert;

use convert::{point_to_parry, pose_to_parry};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::Pose;
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, Cylinder, SharedShape};
use primgrasp_robot::{LinkGeometry, Robot};

/// What an obstacle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleKind {
    /// The support surface.
    Table,
    /// Object `id` of the segmentation.
    Object(usize),
}

/// One obstacle.
#[derive(Clone)]
pub struct Obstacle {
    /// Table or object.
    pub kind: ObstacleKind,
    /// The shape, in the base frame (pose identity unless stated).
    pub shape: SharedShape,
    /// Its pose in the base frame.
    pub pose: Pose,
    /// Its bounding box in the base frame (the broad phase of every check).
    pub aabb: Aabb,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle")
            .field("kind", &self.kind)
            .finish_non_exhaustive()
    }
}

impl Obstacle {
    /// An obstacle, with its bounding box.
    pub fn new(kind: ObstacleKind, shape: SharedShape, pose: Pose) -> Self {
        let aabb = shape.compute_aabb(&pose);
        Obstacle {
            kind,
            shape,
            pose,
            aabb,
        }
    }

    /// "table" or "object N".
    pub fn name(&self) -> String {
        match self.kind {
            ObstacleKind::Table => "table".into(),
            ObstacleKind::Object(i) => format!("object {i}"),
        }
    }
}

/// Errors in building the world.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum WorldError {
    /// Too few or degenerate points for a hull.
    Degenerate(String),
}

impl std::fmt::Display for WorldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WorldError::Degenerate(what) => write!(f, "{what}: points span no volume"),
        }
    }
}

impl std::error::Error for WorldError {}

/// The obstacles of one scene.
#[derive(Debug, Clone, Default)]
pub struct World {
    /// Table first, then the objects.
    pub obstacles: Vec<Obstacle>,
}

/// Projects `p` onto the plane n·x + d = 0.
fn onto_plane(p: &Point3<f64>, n: &Vector3<f64>, d: f64) -> Point3<f64> {
    p - n * (n.dot(&p.coords) + d)
}

impl World {
    /// Adds the table: the slab of `thickness` below the plane n·x + d = 0 (base frame, n up)
    /// over the hull of `inliers`.
    pub fn add_table(
        &mut self,
        normal: &Vector3<f64>,
        d: f64,
        inliers: &[Point3<f64>],
        thickness: f64,
    ) -> Result<(), WorldError> {
        let step = (inliers.len() / 4000).max(1);
        let mut pts = Vec::with_capacity(2 * inliers.len() / step + 2);
        for p in inliers.iter().step_by(step) {
            let top = onto_plane(p, normal, d);
            pts.push(point_to_parry(&top));
            pts.push(point_to_parry(&(top - normal * thickness)));
        }
        let hull = ConvexPolyhedron::from_convex_hull(&pts)
            .ok_or_else(|| WorldError::Degenerate("table inliers".into()))?;
        self.obstacles.push(Obstacle::new(
            ObstacleKind::Table,
            SharedShape::new(hull),
            Pose::IDENTITY,
        ));
        Ok(())
    }

    /// Adds object `id`: the hull of `points` and of their projections onto the table plane.
    pub fn add_object(
        &mut self,
        id: usize,
        points: &[Point3<f64>],
        normal: &Vector3<f64>,
        d: f64,
    ) -> Result<(), WorldError> {
        let step = (points.len() / 3000).max(1);
        let mut pts = Vec::with_capacity(2 * points.len() / step + 2);
        for p in points.iter().step_by(step) {
            pts.push(point_to_parry(p));
            pts.push(point_to_parry(&onto_plane(p, normal, d)));
        }
        let hull = ConvexPolyhedron::from_convex_hull(&pts)
            .ok_or_else(|| WorldError::Degenerate(format!("object {id}")))?;
        self.obstacles.push(Obstacle::new(
            ObstacleKind::Object(id),
            SharedShape::new(hull),
            Pose::IDENTITY,
        ));
        Ok(())
    }

    /// Adds a box obstacle (for scene files and tests).
    pub fn add_box(&mut self, kind: ObstacleKind, pose: &Isometry3<f64>, half: &Vector3<f64>) {
        self.obstacles.push(Obstacle::new(
            kind,
            SharedShape::new(Cuboid::new(convert::vec_to_parry(half))),
            pose_to_parry(pose),
        ));
    }
}

impl World {
    /// The first obstacle that `shape` at `pose` touches, skipping those `skip` says.
    pub fn first_hit(
        &self,
        shape: &SharedShape,
        pose: &Pose,
        skip: &dyn Fn(ObstacleKind) -> bool,
    ) -> Option<ObstacleKind> {
        let bb = shape.compute_aabb(pose);
        self.obstacles
            .iter()
            .filter(|o| !skip(o.kind) && o.aabb.intersects(&bb))
            .find(|o| {
                query::intersection_test(pose, shape.as_ref(), &o.pose, o.shape.as_ref())
                    .map(|r| r.intersecting)
                    .unwrap_or(true)
            })
            .map(|o| o.kind)
    }

    /// Takes object `id` out of the world (to attach it to the gripper).
    pub fn remove_object(&mut self, id: usize) -> Option<Obstacle> {
        let i = self
            .obstacles
            .iter()
            .position(|o| o.kind == ObstacleKind::Object(id))?;
        Some(self.obstacles.remove(i))
    }
}

/// A robot link's shape, posed in its link frame.
#[derive(Clone)]
struct LinkPart {
    link: usize,
    local: Isometry3<f64>,
    shape: SharedShape,
}

/// What touched what.
#[derive(Debug, Clone, PartialEq)]
pub enum Contact {
    /// Two links of the robot.
    SelfCollision {
        /// One link.
        a: String,
        /// The other.
        b: String,
    },
    /// A link and an obstacle.
    World {
        /// The link.
        link: String,
        /// The obstacle.
        obstacle: ObstacleKind,
    },
    /// A link closer to an obstacle than the collider's [`RobotCollider::clearance`], without
    /// touching it.
    Near {
        /// The link.
        link: String,
        /// The obstacle.
        obstacle: ObstacleKind,
        /// How far apart they are, m.
        distance_m: f64,
        /// The clearance they must keep, m.
        clearance_m: f64,
    },
}

impl std::fmt::Display for Contact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Contact::SelfCollision { a, b } => write!(f, "{a} with {b} (self-collision)"),
            Contact::World { link, obstacle } => match obstacle {
                ObstacleKind::Table => write!(f, "{link} with the table"),
                ObstacleKind::Object(i) => write!(f, "{link} with object {i}"),
            },
            Contact::Near {
                link,
                obstacle,
                distance_m,
                clearance_m,
            } => {
                let what = match obstacle {
                    ObstacleKind::Table => "the table".to_string(),
                    ObstacleKind::Object(i) => format!("object {i}"),
                };
                write!(
                    f,
                    "{link} {:.1} mm from {what}, within the {:.1} mm clearance",
                    distance_m * 1e3,
                    clearance_m * 1e3
                )
            }
        }
    }
}

/// The robot's collision shapes and the checks against itself and a [`World`].
#[derive(Clone)]
pub struct RobotCollider {
    parts: Vec<LinkPart>,
    link_names: Vec<String>,
    /// Link-pair checks in use (a < b, not disabled, both with shapes).
    self_pairs: Vec<(usize, usize)>,
    /// Links never checked against the table (those resting on it: the base).
    pub table_exempt: Vec<usize>,
    /// The distance every link must keep from the world's obstacles, m (0: only contact
    /// counts). Self-collision is checked for contact only.
    pub clearance: f64,
}

impl std::fmt::Debug for RobotCollider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotCollider")
            .field("parts", &self.parts.len())
            .field("self_pairs", &self.self_pairs.len())
            .finish()
    }
}

/// parry's cylinders and capsules run along y; URDF's along z.
fn z_to_y() -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    )
}

impl RobotCollider {
    /// The collider of `robot`, with every link pair checked except `robot.disabled_pairs`.
    pub fn new(robot: &Robot) -> Self {
        let parts: Vec<LinkPart> = robot
            .shapes
            .iter()
            .map(|s| {
                let (local, shape) = match s.geometry {
                    LinkGeometry::Cuboid { half } => (
                        s.origin,
                        SharedShape::new(Cuboid::new(convert::vec_to_parry(&half))),
                    ),
                    LinkGeometry::Cylinder {
                        radius,
                        half_length,
                    } => (
                        s.origin * z_to_y(),
                        SharedShape::new(Cylinder::new(half_length, radius)),
                    ),
                    LinkGeometry::Capsule {
                        radius,
                        half_length,
                    } => (
                        s.origin,
                        SharedShape::new(Capsule::new_z(half_length, radius)),
                    ),
                    LinkGeometry::Sphere { radius } => {
                        (s.origin, SharedShape::new(Ball::new(radius)))
                    }
                };
                LinkPart {
                    link: s.link,
                    local,
                    shape,
                }
            })
            .collect();
        let mut with_shape: Vec<usize> = parts.iter().map(|p| p.link).collect();
        with_shape.sort_unstable();
        with_shape.dedup();
        let mut self_pairs = Vec::new();
        for (i, &a) in with_shape.iter().enumerate() {
            for &b in &with_shape[i + 1..] {
                if !robot.disabled_pairs.contains(&(a, b)) {
                    self_pairs.push((a, b));
                }
            }
        }
        let base = robot
            .tree
            .links
            .iter()
            .position(|l| l.parent.is_none())
            .unwrap_or(0);
        // The base link and any link rigidly fixed to it rest on the table.
        let table_exempt = robot
            .tree
            .links
            .iter()
            .enumerate()
            .filter(|(i, l)| *i == base || (l.parent == Some(base) && l.joint_is_fixed()))
            .map(|(i, _)| i)
            .collect();
        RobotCollider {
            parts,
            link_names: robot.tree.links.iter().map(|l| l.name.clone()).collect(),
            self_pairs,
            table_exempt,
            clearance: 0.0,
        }
    }

    /// The collider keeping `clearance` m from the world's obstacles (negative: 0).
    pub fn with_clearance(mut self, clearance: f64) -> Self {
        self.clearance = clearance.max(0.0);
        self
    }

    /// Link indices that carry shapes.
    pub fn links_with_shapes(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.parts.iter().map(|p| p.link).collect();
        v.dedup();
        v
    }

    /// Replaces the self-collision pairs (for the pair-generation script).
    pub fn set_self_pairs(&mut self, pairs: Vec<(usize, usize)>) {
        self.self_pairs = pairs;
    }

    /// The posed parts at link poses `poses` (from `Tree::link_poses`).
    fn posed<'a>(
        &'a self,
        poses: &'a [Isometry3<f64>],
    ) -> impl Iterator<Item = (usize, Pose, &'a SharedShape)> + 'a {
        self.parts
            .iter()
            .map(move |p| (p.link, pose_to_parry(&(poses[p.link] * p.local)), &p.shape))
    }

    /// The posed parts with their bounding boxes.
    fn posed_boxed<'a>(
        &'a self,
        poses: &'a [Isometry3<f64>],
    ) -> Vec<(usize, Pose, &'a SharedShape, Aabb)> {
        self.posed(poses)
            .map(|(l, p, s)| {
                let bb = s.compute_aabb(&p);
                (l, p, s, bb)
            })
            .collect()
    }

    /// Whether links `a` and `b` touch at link poses `poses`.
    pub fn links_touch(&self, poses: &[Isometry3<f64>], a: usize, b: usize) -> bool {
        let pa: Vec<_> = self.posed(poses).filter(|(l, ..)| *l == a).collect();
        let pb: Vec<_> = self.posed(poses).filter(|(l, ..)| *l == b).collect();
        pa.iter().any(|(_, p1, s1)| {
            pb.iter().any(|(_, p2, s2)| {
                query::intersection_test(p1, s1.as_ref(), p2, s2.as_ref())
                    .map(|r| r.intersecting)
                    .unwrap_or(true)
            })
        })
    }

    /// The first contact at link poses `poses`, or `None` when free. `allowed(link, obstacle)`
    /// exempts a link–obstacle pair (fingers on the target at the grasp). With a
    /// [`clearance`](Self::clearance), a link within it of an obstacle is [`Contact::Near`],
    /// reported only when nothing is in contact.
    pub fn first_contact(
        &self,
        poses: &[Isometry3<f64>],
        world: &World,
        allowed: &dyn Fn(usize, ObstacleKind) -> bool,
    ) -> Option<Contact> {
        let posed = self.posed_boxed(poses);
        let c = self.clearance;
        let mut near = None;
        for o in &world.obstacles {
            let obb = if c > 0.0 { o.aabb.loosened(c) } else { o.aabb };
            for (link, pose, shape, bb) in &posed {
                if !bb.intersects(&obb) {
                    continue;
                }
                if o.kind == ObstacleKind::Table && self.table_exempt.contains(link) {
                    continue;
                }
                if allowed(*link, o.kind) {
                    continue;
                }
                let link = || self.link_names[*link].clone();
                if c > 0.0 {
                    // One query tells contact, nearness within the clearance, and clear.
                    match query::closest_points(pose, shape.as_ref(), &o.pose, o.shape.as_ref(), c)
                    {
                        Ok(query::ClosestPoints::Disjoint) => {}
                        Ok(query::ClosestPoints::WithinMargin(a, b)) => {
                            // A contact elsewhere is the worse news: keep looking for one.
                            near.get_or_insert_with(|| Contact::Near {
                                link: link(),
                                obstacle: o.kind,
                                distance_m: (a - b).length(),
                                clearance_m: c,
                            });
                        }
                        Ok(query::ClosestPoints::Intersecting) | Err(_) => {
                            return Some(Contact::World {
                                link: link(),
                                obstacle: o.kind,
                            })
                        }
                    }
                    continue;
                }
                let hit = query::intersection_test(pose, shape.as_ref(), &o.pose, o.shape.as_ref())
                    .map(|r| r.intersecting)
                    .unwrap_or(true);
                if hit {
                    return Some(Contact::World {
                        link: link(),
                        obstacle: o.kind,
                    });
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            for (la, pa, sa, ba) in posed.iter().filter(|p| p.0 == a) {
                for (_, pb, sb, bb) in posed.iter().filter(|p| p.0 == b) {
                    if !ba.intersects(bb) {
                        continue;
                    }
                    let hit = query::intersection_test(pa, sa.as_ref(), pb, sb.as_ref())
                        .map(|r| r.intersecting)
                        .unwrap_or(true);
                    if hit {
                        return Some(Contact::SelfCollision {
                            a: self.link_names[*la].clone(),
                            b: self.link_names[b].clone(),
                        });
                    }
                }
            }
        }
        near
    }

    /// Link name by index.
    pub fn link_name(&self, i: usize) -> &str {
        &self.link_names[i]
    }

    /// The first robot link that `shape` at `pose` touches, skipping `touch_links` (MoveIt's
    /// attached-object touch links).
    pub fn link_hit(
        &self,
        poses: &[Isometry3<f64>],
        shape: &SharedShape,
        pose: &Pose,
        touch_links: &[usize],
    ) -> Option<String> {
        let bb = shape.compute_aabb(pose);
        self.posed(poses)
            .filter(|(l, p, s)| !touch_links.contains(l) && s.compute_aabb(p).intersects(&bb))
            .find(|(_, p, s)| {
                query::intersection_test(p, s.as_ref(), pose, shape.as_ref())
                    .map(|r| r.intersecting)
                    .unwrap_or(true)
            })
            .map(|(l, ..)| self.link_names[l].clone())
    }
}
