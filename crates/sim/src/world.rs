//! The rapier world of one simulated pick, and its run.

use crate::{
    judge, tilt_deg, xyz_xyzw, Frame, LinkHulls, Outcome, SimError, SimParams, SimReport,
    Trajectory,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;
use parry3d_f64::transformation::vhacd::VHACDParameters;
use primgrasp_robot::{LinkGeometry, Robot};
use primgrasp_synth::solid::{ObjectSolid, Solid};
use primgrasp_synth::{ObjectSpec, SceneSpec, TableSpec};
use primgrasp_world::convert::{point_to_parry, pose_from_parry, pose_to_parry};
use rapier3d_f64::math::{Pose, Vector};
use rapier3d_f64::prelude::{
    ActiveCollisionTypes, ActiveHooks, CoefficientCombineRule, ColliderBuilder, ColliderHandle,
    FrictionModel, GenericJointBuilder, ImpulseJointHandle, IntegrationParameters, JointAxesMask,
    JointAxis, MassProperties, MotorModel, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};
use std::collections::HashMap;
use std::path::PathBuf;

/// Convex decompositions of mesh objects, by file and scale, so that a mesh seen in many poses
/// is decomposed once.
#[derive(Default)]
pub struct ShapeCache {
    meshes: HashMap<(PathBuf, u64), SharedShape>,
}

/// One object of a simulated scene.
#[derive(Clone)]
pub struct ObjectBody {
    /// Its collision shape, body frame.
    pub shape: SharedShape,
    /// Its ground truth and pose.
    pub solid: ObjectSolid,
}

/// A scene's fixed and dynamic parts, ready to simulate many times.
#[derive(Clone)]
pub struct SimScene {
    /// The table.
    pub table: TableSpec,
    /// The objects, in scene order.
    pub objects: Vec<ObjectBody>,
}

impl SimScene {
    /// Builds the shapes of every object of `spec`.
    pub fn new(spec: &SceneSpec, cache: &mut ShapeCache) -> Result<Self, SimError> {
        let solids = primgrasp_synth::solid::solids(spec)?;
        let mut objects = Vec::with_capacity(solids.len());
        for (index, (solid, o)) in solids.into_iter().zip(&spec.objects).enumerate() {
            let shape = match &solid.solid {
                Solid::Ball { radius } => SharedShape::ball(*radius),
                Solid::Cuboid { half } => SharedShape::cuboid(half.x, half.y, half.z),
                Solid::Cylinder {
                    radius,
                    half_height,
                } => SharedShape::cylinder(*half_height, *radius),
                Solid::Convex(pieces) => {
                    let parts: Option<Vec<_>> = pieces
                        .iter()
                        .map(|p| {
                            let pts: Vec<_> = p.iter().map(point_to_parry).collect();
                            SharedShape::convex_hull(&pts).map(|s| (Pose::IDENTITY, s))
                        })
                        .collect();
                    SharedShape::compound(parts.ok_or_else(|| SimError::Shape {
                        index,
                        why: "a degenerate convex piece".into(),
                    })?)
                }
                Solid::Mesh {
                    vertices,
                    triangles,
                } => {
                    let key = match o {
                        ObjectSpec::Mesh { path, scale, .. } => {
                            (spec.base_dir.join(path), scale.to_bits())
                        }
                        _ => (PathBuf::new(), 0),
                    };
                    if let Some(s) = cache.meshes.get(&key) {
                        s.clone()
                    } else {
                        let v: Vec<_> = vertices.iter().map(point_to_parry).collect();
                        let params = VHACDParameters {
                            resolution: 32,
                            ..VHACDParameters::default()
                        };
                        let s =
                            SharedShape::convex_decomposition_with_params(&v, triangles, &params);
                        cache.meshes.insert(key, s.clone());
                        s
                    }
                }
            };
            objects.push(ObjectBody { shape, solid });
        }
        Ok(SimScene {
            table: spec.table.clone(),
            objects,
        })
    }

    /// The object nearest `p` (base frame), by the distance from `p` to its bounding box (0
    /// inside, so a point in a cup's cavity belongs to the cup), ties broken by the distance to
    /// its centre; with that box distance.
    pub fn nearest(&self, p: &Point3<f64>) -> Option<(usize, f64)> {
        use parry3d_f64::query::PointQuery;
        self.objects
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let pose = pose_to_parry(&o.solid.base_from_body);
                let aabb = o.shape.compute_aabb(&pose);
                let d = aabb.distance_to_local_point(point_to_parry(p), true);
                let centre = (o.solid.base_from_body.translation.vector - p.coords).norm();
                (i, d, centre)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)))
            .map(|(i, d, _)| (i, d))
    }
}

/// What first pushed a non-target object (over [`judge::PUSH_N`]) and what first touched it,
/// each with the time ([`SimWorld::note_contacts`]).
type Contacts = (Option<(Part, f64)>, Option<(Part, f64)>);

/// The scene's first seconds, while the objects settle on the table, in which touches are not
/// counted ([`SimWorld::note_contacts`]).
const SETTLE_S: f64 = 0.1;

/// Which simulated body a collider belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    /// The table or the floor.
    Fixed,
    /// Arm link (tree index).
    Link(usize),
    /// Finger 0 or 1.
    Finger(usize),
    /// Object index.
    Object(usize),
}

struct FingerBody {
    body: RigidBodyHandle,
    joint: ImpulseJointHandle,
    /// The tree link of the proximal phalanx.
    link: usize,
    /// Its parent link (the hand).
    parent: usize,
    /// Its closed limit, rad.
    upper: f64,
    colliders: Vec<ColliderHandle>,
}

pub(crate) struct SimWorld<'a> {
    robot: &'a Robot,
    world: PhysicsWorld,
    /// Arm links with a kinematic body: (tree index, body).
    links: Vec<(usize, RigidBodyHandle)>,
    fingers: Vec<FingerBody>,
    objects: Vec<RigidBodyHandle>,
    object_colliders: Vec<ColliderHandle>,
    parts: HashMap<ColliderHandle, Part>,
    poses: Vec<Isometry3<f64>>,
}

/// The fingers of `robot`: the links of moving joints that are held while planning and whose
/// parent is not (the proximal phalanges), and for every link the finger it rides with
/// ([`primgrasp_robot::kin::Tree::fingers`]).
pub fn fingers(robot: &Robot) -> (Vec<usize>, Vec<Option<usize>>) {
    robot.tree.fingers()
}

/// Every link's pose at arm configuration `q` with the fingers (in [`fingers`] order) at
/// `finger_angles`, rad.
pub fn link_poses(robot: &Robot, q: &[f64], finger_angles: &[f64]) -> Vec<Isometry3<f64>> {
    let mut out = Vec::with_capacity(robot.tree.links.len());
    robot
        .tree
        .link_poses_with_fingers(q, &robot.tree.fingers().0, finger_angles, &mut out);
    out
}

/// The triangles of a parry shape (balls, boxes, cylinders, convex polyhedra and compounds of
/// them), in its own frame, for pictures.
pub fn triangles(shape: &SharedShape) -> Vec<[Point3<f64>; 3]> {
    use primgrasp_world::convert::vec_from_parry;
    let mesh = |(v, t): (Vec<Vector>, Vec<[u32; 3]>)| -> Vec<[Point3<f64>; 3]> {
        t.iter()
            .map(|f| f.map(|i| Point3::from(vec_from_parry(&v[i as usize]))))
            .collect()
    };
    if let Some(b) = shape.as_ball() {
        mesh(b.to_trimesh(12, 24))
    } else if let Some(c) = shape.as_cuboid() {
        mesh(c.to_trimesh())
    } else if let Some(c) = shape.as_cylinder() {
        mesh(c.to_trimesh(32))
    } else if let Some(c) = shape.as_convex_polyhedron() {
        mesh(c.to_trimesh())
    } else if let Some(c) = shape.as_compound() {
        c.shapes()
            .iter()
            .flat_map(|(pose, s)| {
                let p = pose_from_parry(pose);
                triangles(s).into_iter().map(move |t| t.map(|v| p * v))
            })
            .collect()
    } else {
        Vec::new()
    }
}

/// The solver settings of every simulation with `params` until the close (for harnesses that
/// build their own rapier world, such as the friction sanity test; a grip takes
/// `grip_solver_iterations` for `num_solver_iterations` from the close on).
pub fn integration_parameters(params: &SimParams) -> IntegrationParameters {
    IntegrationParameters {
        dt: params.dt_s,
        num_solver_iterations: params.solver_iterations,
        // Contacts between 2 cm fingers and 3 cm objects: no stale recycled contacts, and a
        // millimetre of slop.
        contact_recycling: false,
        normalized_allowed_linear_error: 0.001,
        max_ccd_substeps: 1,
        // Joint rows (the fingers on the hand) start from the last step's impulses.
        warmstart_joints: true,
        // Four Gauss–Seidel sweeps per substep: a can squeezed between two fingers on a
        // kinematic hand converges to the motors' stall torque (one sweep let it slip 16 mm).
        num_internal_pgs_iterations: 4,
        // One Coulomb cone per contact point (rapier's default solves one per four).
        friction_model: FrictionModel::Coulomb,
        contact_softness: rapier3d_f64::dynamics::SpringCoefficients::new(params.contact_hz, 10.0),
        ..IntegrationParameters::default()
    }
}

fn iso(p: &Pose) -> Isometry3<f64> {
    pose_from_parry(p)
}

/// The rotation that turns x onto z (rapier's revolute joints turn about their frames' x).
fn x_to_z() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2),
    )
}

/// The collision shapes of tree link `link`, link frame: its hull from `hulls`, or else its
/// URDF collision primitives (cylinders and capsules turned from URDF's z to parry's y).
pub fn link_shapes(
    robot: &Robot,
    hulls: &LinkHulls,
    link: usize,
) -> Vec<(Isometry3<f64>, SharedShape)> {
    if let Some(h) = hulls.shapes.get(&link) {
        return vec![(Isometry3::identity(), h.clone())];
    }
    robot
        .shapes
        .iter()
        .filter(|s| s.link == link)
        .map(|s| {
            let shape = match s.geometry {
                LinkGeometry::Cuboid { half } => SharedShape::cuboid(half.x, half.y, half.z),
                // parry's cylinders and capsules run along y; URDF's along z.
                LinkGeometry::Cylinder {
                    radius,
                    half_length,
                } => SharedShape::cylinder(half_length, radius),
                LinkGeometry::Capsule {
                    radius,
                    half_length,
                } => SharedShape::capsule_y(half_length, radius),
                LinkGeometry::Sphere { radius } => SharedShape::ball(radius),
            };
            let turn = match s.geometry {
                LinkGeometry::Cylinder { .. } | LinkGeometry::Capsule { .. } => {
                    Isometry3::from_parts(
                        Translation3::identity(),
                        UnitQuaternion::from_axis_angle(
                            &Vector3::x_axis(),
                            std::f64::consts::FRAC_PI_2,
                        ),
                    )
                }
                _ => Isometry3::identity(),
            };
            (s.origin * turn, shape)
        })
        .collect()
}

impl<'a> SimWorld<'a> {
    pub(crate) fn new(
        robot: &'a Robot,
        hulls: &LinkHulls,
        scene: &SimScene,
        q0: &[f64],
        params: &SimParams,
    ) -> Result<Self, SimError> {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters = integration_parameters(params);
        let mu = params.friction;
        let mut parts = HashMap::new();
        let collider = |shape: SharedShape| {
            ColliderBuilder::new(shape)
                .friction(mu)
                .friction_combine_rule(CoefficientCombineRule::Average)
                .restitution(0.0)
                .restitution_combine_rule(CoefficientCombineRule::Min)
        };

        // Table and floor.
        let t = &scene.table;
        let fixed = world.bodies.insert(RigidBodyBuilder::fixed());
        let table = collider(SharedShape::cuboid(
            t.size[0] / 2.0,
            t.size[1] / 2.0,
            t.thickness / 2.0,
        ))
        .translation(Vector::new(
            t.center[0],
            t.center[1],
            t.top_z - t.thickness / 2.0,
        ));
        let h = world.colliders.insert_with_parent(
            table.active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS),
            fixed,
            &mut world.bodies,
        );
        parts.insert(h, Part::Fixed);
        let floor = collider(SharedShape::cuboid(10.0, 10.0, 0.05)).translation(Vector::new(
            0.0,
            0.0,
            t.floor_z - 0.05,
        ));
        let h = world.colliders.insert_with_parent(
            floor.active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS),
            fixed,
            &mut world.bodies,
        );
        parts.insert(h, Part::Fixed);

        // The arm.
        let tree = &robot.tree;
        let mut poses = Vec::new();
        tree.link_poses(q0, &mut poses);
        let (roots, owner) = fingers(robot);
        let mut links = Vec::new();
        let mut link_body: HashMap<usize, RigidBodyHandle> = HashMap::new();
        for i in 0..tree.links.len() {
            if owner[i].is_some() {
                continue;
            }
            let shapes = link_shapes(robot, hulls, i);
            let carries_finger = roots.iter().any(|&r| tree.links[r].parent == Some(i));
            if shapes.is_empty() && !carries_finger {
                continue;
            }
            let body = world.bodies.insert(
                RigidBodyBuilder::kinematic_position_based().pose(pose_to_parry(&poses[i])),
            );
            for (origin, s) in shapes {
                let c = collider(s)
                    .position(pose_to_parry(&origin))
                    .active_collision_types(
                        ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_FIXED,
                    );
                let h = world
                    .colliders
                    .insert_with_parent(c, body, &mut world.bodies);
                parts.insert(h, Part::Link(i));
            }
            links.push((i, body));
            link_body.insert(i, body);
        }
        let mut fingers = Vec::new();
        for (k, &root) in roots.iter().enumerate() {
            let parent = tree.links[root].parent.unwrap_or(0);
            let Some(&parent_body) = link_body.get(&parent) else {
                continue;
            };
            let body = world.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(pose_to_parry(&poses[root]))
                    .ccd_enabled(true)
                    .additional_mass_properties(MassProperties::new(
                        Vector::ZERO,
                        0.0,
                        Vector::new(0.0, 0.0, params.finger_armature_kgm2),
                    ))
                    .can_sleep(false),
            );
            let mut colliders = Vec::new();
            let root_inv = poses[root].inverse();
            for i in (0..tree.links.len()).filter(|&i| owner[i] == Some(k)) {
                for (origin, s) in link_shapes(robot, hulls, i) {
                    // URDF inertial of each finger link: 0.01 kg (MICO_KINEMATICS.md §1.5).
                    let c = collider(s)
                        .position(pose_to_parry(&(root_inv * poses[i] * origin)))
                        .mass(0.01);
                    let h = world
                        .colliders
                        .insert_with_parent(c, body, &mut world.bodies);
                    parts.insert(h, Part::Finger(k));
                    colliders.push(h);
                }
            }
            let axis_frame = x_to_z();
            let (lo, hi) = joint_limits(robot, root);
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(pose_to_parry(&(tree.links[root].origin * axis_frame)))
                .local_frame2(pose_to_parry(&axis_frame))
                .contacts_enabled(false)
                .limits(JointAxis::AngX, [lo, hi])
                .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                .motor_position(JointAxis::AngX, 0.0, 50.0, 2.0)
                .motor_max_force(JointAxis::AngX, params.finger_torque_nm)
                .build();
            let joint = world.impulse_joints.insert(parent_body, body, joint, true);
            fingers.push(FingerBody {
                body,
                joint,
                link: root,
                parent,
                upper: hi,
                colliders,
            });
        }

        // The objects.
        let mut objects = Vec::new();
        let mut object_colliders = Vec::new();
        for (i, o) in scene.objects.iter().enumerate() {
            let body = world.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(pose_to_parry(&o.solid.base_from_body))
                    .ccd_enabled(true),
            );
            let c = collider(o.shape.clone());
            // A box's faces carry a lying cylinder as the table does (`contact`).
            let c = if o.shape.as_cuboid().is_some() {
                c.active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
            } else {
                c
            };
            let c = match o.solid.mass {
                Some(m) => c.mass(m * params.mass_scale),
                None => c.density(o.solid.density * params.mass_scale),
            };
            let h = world
                .colliders
                .insert_with_parent(c, body, &mut world.bodies);
            parts.insert(h, Part::Object(i));
            objects.push(body);
            object_colliders.push(h);
        }
        Ok(SimWorld {
            robot,
            world,
            links,
            fingers,
            objects,
            object_colliders,
            parts,
            poses,
        })
    }

    fn set_arm(&mut self, q: &[f64]) {
        self.robot.tree.link_poses(q, &mut self.poses);
        for &(i, b) in &self.links {
            if let Some(body) = self.world.bodies.get_mut(b) {
                body.set_next_kinematic_position(pose_to_parry(&self.poses[i]));
            }
        }
    }

    fn finger_angle(&self, f: &FingerBody) -> f64 {
        let (Some(a), Some(b)) = (
            self.world.bodies.get(self.links_body(f.parent)),
            self.world.bodies.get(f.body),
        ) else {
            return 0.0;
        };
        let rel = self.robot.tree.links[f.link].origin.inverse()
            * iso(a.position()).inverse()
            * iso(b.position());
        let r = rel.rotation.scaled_axis();
        r.z
    }

    fn links_body(&self, link: usize) -> RigidBodyHandle {
        self.links
            .iter()
            .find(|(i, _)| *i == link)
            .map(|x| x.1)
            .unwrap_or_else(RigidBodyHandle::invalid)
    }

    /// The finger drive, once the close is commanded: a DC motor's torque–speed line, stall
    /// torque `finger_torque_nm` falling to 0 at `finger_speed_rad_s` (rapier's velocity motor
    /// with damping = torque / speed), on the finger's reflected drive inertia
    /// ([`SimParams::finger_armature_kgm2`]); a finger at its closed limit stops.
    fn drive_fingers(&mut self, params: &SimParams) {
        for k in 0..self.fingers.len() {
            let angle = self.finger_angle(&self.fingers[k]);
            let f = &self.fingers[k];
            let at_limit = angle >= f.upper - 0.005;
            let speed = if at_limit {
                0.0
            } else {
                params.finger_speed_rad_s
            };
            if let Some(j) = self.world.impulse_joints.get_mut(f.joint, true) {
                j.data
                    .set_motor(
                        JointAxis::AngX,
                        0.0,
                        speed,
                        0.0,
                        params.finger_torque_nm / params.finger_speed_rad_s,
                    )
                    .set_motor_max_force(JointAxis::AngX, params.finger_torque_nm);
            }
        }
    }

    fn object_pose(&self, i: usize) -> Isometry3<f64> {
        self.world
            .bodies
            .get(self.objects[i])
            .map(|b| iso(b.position()))
            .unwrap_or_else(Isometry3::identity)
    }

    /// The net normal force of finger `k` (both phalanges) on object `target`, N (0 without
    /// contact).
    fn finger_force(&self, k: usize, target: usize, dt: f64) -> f64 {
        let oc = self.object_colliders[target];
        let net: Vector3<f64> = self.fingers[k]
            .colliders
            .iter()
            .filter_map(|&c| self.world.narrow_phase.contact_pair(c, oc))
            .filter(|p| p.has_any_active_contact())
            .map(|p| primgrasp_world::convert::vec_from_parry(&p.total_impulse()))
            .sum();
        net.norm() / dt
    }

    /// The deepest penetration of finger `k` (both phalanges) into object `target`, m (0 without
    /// contact).
    fn finger_depth(&self, k: usize, target: usize) -> f64 {
        let oc = self.object_colliders[target];
        self.fingers[k]
            .colliders
            .iter()
            .filter_map(|&c| self.world.narrow_phase.contact_pair(c, oc))
            .filter(|p| p.has_any_active_contact())
            .filter_map(|p| p.find_deepest_contact().map(|(_, c)| -c.dist))
            .fold(0.0, f64::max)
    }

    /// The first push, before the close, of an arm part on the table or a non-target object
    /// (or of a non-finger link on the target).
    fn push(&self, target: usize, dt: f64) -> Option<String> {
        for pair in self.world.narrow_phase.contact_pairs() {
            let (Some(&a), Some(&b)) = (
                self.parts.get(&pair.collider1),
                self.parts.get(&pair.collider2),
            ) else {
                continue;
            };
            let (arm, other) = match (a, b) {
                (Part::Link(_) | Part::Finger(_), o) | (o, Part::Link(_) | Part::Finger(_)) => (
                    if matches!(a, Part::Link(_) | Part::Finger(_)) {
                        a
                    } else {
                        b
                    },
                    o,
                ),
                _ => continue,
            };
            if matches!(other, Part::Link(_) | Part::Finger(_)) {
                continue;
            }
            if matches!((arm, other), (Part::Finger(_), Part::Object(o)) if o == target) {
                continue;
            }
            let force = if pair.has_any_active_contact() {
                pair.total_impulse_magnitude() / dt
            } else {
                0.0
            };
            let deep = pair
                .find_deepest_contact()
                .map(|(_, c)| -c.dist)
                .unwrap_or(0.0);
            let kinematic_fixed = matches!(arm, Part::Link(_)) && other == Part::Fixed;
            if force > judge::PUSH_N || (kinematic_fixed && deep > judge::PENETRATION_M) {
                let who = self.part_name(arm, target);
                let what = self.part_name(other, target);
                return Some(if force > judge::PUSH_N {
                    format!("{who} pushed {what} with {force:.1} N")
                } else {
                    format!("{who} reached {:.1} mm into {what}", deep * 1e3)
                });
            }
        }
        None
    }

    /// Records, for each non-target object, the first robot part or the target itself that
    /// pushes on it with more than [`judge::PUSH_N`], the force a `collision` takes
    /// (`contacts[o].0`), and the first that touches it with any force after the scene's first
    /// [`SETTLE_S`] (`contacts[o].1`: rapier also keeps contacts predicted a millimetre or two
    /// ahead of a touch, which carry next to nothing while the objects settle): what and when.
    fn note_contacts(&self, target: usize, t: f64, dt: f64, contacts: &mut [Contacts]) {
        for pair in self.world.narrow_phase.contact_pairs() {
            let impulse = pair.total_impulse_magnitude();
            if !pair.has_any_active_contact() || impulse <= 0.0 {
                continue;
            }
            let (Some(&a), Some(&b)) = (
                self.parts.get(&pair.collider1),
                self.parts.get(&pair.collider2),
            ) else {
                continue;
            };
            for (this, by) in [(a, b), (b, a)] {
                let Part::Object(o) = this else { continue };
                let Some(c) = contacts.get_mut(o).filter(|_| o != target) else {
                    continue;
                };
                if !matches!(by, Part::Link(_) | Part::Finger(_)) && by != Part::Object(target) {
                    continue;
                }
                if c.0.is_none() && impulse / dt > judge::PUSH_N {
                    c.0 = Some((by, t));
                }
                if c.1.is_none() && t > SETTLE_S {
                    c.1 = Some((by, t));
                }
            }
        }
    }

    /// An arm link's or finger's URDF link name, or "the target (object o)" for the target.
    fn part_name(&self, p: Part, target: usize) -> String {
        match p {
            Part::Link(i) => self.robot.tree.links[i].name.clone(),
            Part::Finger(k) => self.robot.tree.links[self.fingers[k].link].name.clone(),
            Part::Object(o) if o == target => format!("the target (object {o})"),
            Part::Object(o) => format!("object {o}"),
            Part::Fixed => "the table".to_string(),
        }
    }

    fn frame(&self, t: f64, q: &[f64]) -> Frame {
        let f = |k: usize| self.fingers.get(k).map_or(0.0, |f| self.finger_angle(f));
        Frame {
            t_s: (t * 1e6).round() / 1e6,
            q: q.to_vec(),
            fingers: [f(0), f(1)],
            objects: (0..self.objects.len())
                .map(|i| xyz_xyzw(&self.object_pose(i)))
                .collect(),
        }
    }

    pub(crate) fn run(
        &mut self,
        traj: &Trajectory<'_>,
        target: usize,
        params: &SimParams,
    ) -> Result<SimReport, SimError> {
        let dt = params.dt_s;
        let n = traj.points.len();
        let plan_end = (n - 1) as f64 * traj.dt_s;
        // The lift starts at the first sample after the close whose configuration differs from
        // the one before it.
        let close_index = ((traj.close_time_s / traj.dt_s).round() as usize).min(n - 1);
        let lift_index = (close_index + 1..n)
            .find(|&i| traj.points[i] != traj.points[i - 1])
            .map(|i| i - 1)
            .unwrap_or(n - 1);
        let lift_start = lift_index as f64 * traj.dt_s;
        let starts: Vec<Isometry3<f64>> = (0..self.objects.len())
            .map(|i| self.object_pose(i))
            .collect();
        let q_at = |t: f64| -> Vec<f64> {
            let x = (t / traj.dt_s).clamp(0.0, (n - 1) as f64);
            let i = (x.floor() as usize).min(n - 2);
            let s = x - i as f64;
            traj.points[i]
                .iter()
                .zip(&traj.points[i + 1])
                .map(|(a, b)| a + (b - a) * s)
                .collect()
        };
        let steps = ((plan_end + params.hold_s) / dt).ceil() as usize;
        let frame_every = if params.frame_every_s > 0.0 {
            ((params.frame_every_s / dt).round() as usize).max(1)
        } else {
            usize::MAX
        };
        let mut frames = Vec::new();
        let mut collision: Option<String> = None;
        let mut knocked: Option<String> = None;
        let mut closed = false;
        let mut grip: Option<([f64; 2], [f64; 2])> = None;
        let mut penetration = 0.0;
        let mut lost_since: [Option<f64>; 2] = [None, None];
        let mut lost: Option<(f64, usize)> = None;
        let mut tool_from_target_at_lift: Option<Isometry3<f64>> = None;
        let mut contacts: Vec<Contacts> = vec![(None, None); self.objects.len()];
        if frame_every != usize::MAX {
            frames.push(self.frame(0.0, &traj.points[0]));
        }
        for step in 1..=steps {
            let t = step as f64 * dt;
            let t0 = t - dt;
            if !closed && t0 >= traj.close_time_s - 1e-9 {
                closed = true;
                // The grip needs the converged solver; the approach does not.
                self.world.integration_parameters.num_solver_iterations =
                    params.grip_solver_iterations;
            }
            let q = q_at(t);
            self.set_arm(&q);
            if closed {
                self.drive_fingers(params);
            }
            self.world
                .step_with_events(&crate::contact::CylinderOnFace, &());
            self.note_contacts(target, t, dt, &mut contacts);
            if !closed || t < traj.close_time_s {
                if collision.is_none() {
                    collision = self.push(target, dt).map(|c| format!("{c} at {t:.2} s"));
                }
                if knocked.is_none() {
                    let now = self.object_pose(target);
                    let moved = (now.translation.vector - starts[target].translation.vector).norm();
                    let tilt = tilt_deg(&starts[target], &now);
                    if moved > judge::MOVED_M || tilt > judge::TIPPED_DEG {
                        knocked = Some(format!(
                            "the target moved {:.0} mm and tilted {tilt:.0}° by {t:.2} s, before the close",
                            moved * 1e3
                        ));
                    }
                }
            }
            if grip.is_none() && t >= lift_start {
                let forces = [
                    self.finger_force(0, target, dt),
                    self.finger_force(1, target, dt),
                ];
                let angles = [
                    self.fingers.first().map_or(0.0, |f| self.finger_angle(f)),
                    self.fingers.get(1).map_or(0.0, |f| self.finger_angle(f)),
                ];
                grip = Some((forces, angles));
                penetration = self
                    .finger_depth(0, target)
                    .max(self.finger_depth(1, target));
                let tool = self.poses[self.robot.tip];
                tool_from_target_at_lift = Some(tool.inverse() * self.object_pose(target));
            } else if grip.is_some() && lost.is_none() {
                for (k, since) in lost_since.iter_mut().enumerate() {
                    if self.finger_force(k, target, dt) > 0.0 {
                        *since = None;
                    } else {
                        let s = *since.get_or_insert(t);
                        if t - s > judge::LOST_S {
                            lost = Some((s, k));
                        }
                    }
                }
            }
            if step % frame_every == 0 {
                frames.push(self.frame(t, &q));
            }
        }
        let end = self.object_pose(target);
        let lift_height = end.translation.z - starts[target].translation.z;
        let forces_end = [
            self.finger_force(0, target, dt),
            self.finger_force(1, target, dt),
        ];
        let tool = self.poses[self.robot.tip];
        let slip = tool_from_target_at_lift
            .map(|a| ((tool.inverse() * end).translation.vector - a.translation.vector).norm())
            .unwrap_or(0.0);
        let mut worst_other: Option<(usize, f64, f64)> = None;
        for i in (0..self.objects.len()).filter(|&i| i != target) {
            let now = self.object_pose(i);
            let moved = (now.translation.vector - starts[i].translation.vector).norm();
            let tilt = tilt_deg(&starts[i], &now);
            if worst_other.is_none_or(|w| moved > w.1) {
                worst_other = Some((i, moved, tilt));
            }
            if moved > judge::MOVED_M || tilt > judge::TIPPED_DEG {
                worst_other = Some((i, moved.max(judge::MOVED_M + 1e-9), tilt));
                break;
            }
        }
        let (grip_force, grip_angle) = grip.unwrap_or(([0.0; 2], [0.0; 2]));
        let both = grip_force.iter().all(|f| *f > 0.0);
        let other_moved = worst_other.filter(|w| w.1 > judge::MOVED_M || w.2 > judge::TIPPED_DEG);
        let lifted = lift_height >= judge::LIFTED_M && forces_end.iter().all(|f| *f > 0.0);
        // Held when it is up, in both fingers, and nothing else moved; otherwise the first
        // cause in the order of `Outcome`.
        let (outcome, detail) = if lifted && other_moved.is_none() {
            let lapse = lost.map_or(String::new(), |(s, k)| {
                format!("; finger {}'s contact lapsed at {s:.2} s", k + 1)
            });
            (
                Outcome::Held,
                format!(
                    "lifted {:.0} mm with {:.1} N and {:.1} N of grip, {:.1} mm of slip{lapse}",
                    lift_height * 1e3,
                    grip_force[0],
                    grip_force[1],
                    slip * 1e3
                ),
            )
        } else if let Some(c) = collision {
            (Outcome::Collision, c)
        } else if let Some(k) = knocked {
            (Outcome::Knocked, k)
        } else if !both {
            (
                Outcome::Missed,
                format!(
                    "at the lift start ({lift_start:.2} s) the fingers press {:.1} N and {:.1} N on the target, at {:.2} and {:.2} rad",
                    grip_force[0], grip_force[1], grip_angle[0], grip_angle[1]
                ),
            )
        } else if !lifted {
            (
                Outcome::Slipped,
                match lost {
                    Some((s, k)) => format!(
                        "finger {} lost the target at {s:.2} s; it ended {:.0} mm above its start",
                        k + 1,
                        lift_height * 1e3
                    ),
                    None => format!(
                        "the target ended {:.0} mm above its start ({:.0} mm of slip)",
                        lift_height * 1e3,
                        slip * 1e3
                    ),
                },
            )
        } else {
            let (i, moved, tilt) = other_moved.unwrap_or((0, 0.0, 0.0));
            let by = match contacts.get(i).copied().unwrap_or((None, None)) {
                (Some((p, t)), _) => {
                    format!("first pushed by {} at {t:.2} s", self.part_name(p, target))
                }
                (None, Some((p, t))) => format!(
                    "first touched by {} at {t:.2} s, with no push over {} N",
                    self.part_name(p, target),
                    judge::PUSH_N
                ),
                (None, None) => "touched by neither the robot nor the target".to_string(),
            };
            (
                Outcome::Disturbed,
                format!(
                    "object {i} moved {:.0} mm and tilted {tilt:.0}° ({by})",
                    moved * 1e3
                ),
            )
        };
        Ok(SimReport {
            outcome,
            detail,
            target,
            lift_height_m: lift_height,
            grip_force_n: grip_force,
            grip_angle_rad: grip_angle,
            finger_penetration_m: penetration,
            slip_m: slip,
            lift_start_s: lift_start,
            duration_s: steps as f64 * dt,
            max_other_displacement_m: worst_other.map_or(0.0, |w| w.1),
            frames,
        })
    }
}

fn joint_limits(robot: &Robot, link: usize) -> (f64, f64) {
    let name = &robot.tree.links[link].joint;
    robot
        .urdf
        .joints
        .iter()
        .find(|j| &j.name == name)
        .map(|j| (j.limit.lower, j.limit.upper))
        .filter(|(lo, hi)| hi > lo)
        .unwrap_or((0.0, std::f64::consts::PI / 2.0))
}
