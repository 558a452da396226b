//! [`Robot`]: the URDF (read with urdf-rs, checked, and turned into a k chain and the fast
//! kinematic tree), the configuration, link collision shapes and named configurations.

use crate::config::RobotConfig;
use crate::error::{Result, RobotError};
use crate::kin::{Arm, Motion, Source, Tree, TreeLink};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A link's collision primitive, in the link frame (after `origin`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkGeometry {
    /// A box with these half extents.
    Cuboid {
        /// Half extents x, y, z, m.
        half: Vector3<f64>,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Half the length, m.
        half_length: f64,
    },
    /// A capsule along z (URDF `capsule`: `length` between the cap centres).
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Half the distance between the cap centres, m.
        half_length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
}

/// One collision primitive of one link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkShape {
    /// Index of the link in [`Tree::links`].
    pub link: usize,
    /// The primitive's pose in the link frame.
    pub origin: Isometry3<f64>,
    /// The primitive.
    pub geometry: LinkGeometry,
}

/// The loaded robot.
#[derive(Debug, Clone)]
pub struct Robot {
    /// The configuration it was loaded from.
    pub config: RobotConfig,
    /// The URDF as urdf-rs read it (the source of [`Robot::k_chain`]).
    pub urdf: urdf_rs::Robot,
    /// Every link below the base link.
    pub tree: Tree,
    /// The planning chain to the tool.
    pub arm: Arm,
    /// Planning joint names, base to tip (URDF names, `robot.joints`).
    pub joint_names: Vec<String>,
    /// Velocity limits per planning joint, rad/s (URDF `limit velocity`).
    pub velocity_limits: Vec<f64>,
    /// Acceleration limits per planning joint, rad/s² (`[acceleration_limits]`).
    pub acceleration_limits: Vec<f64>,
    /// Collision primitives of every link.
    pub shapes: Vec<LinkShape>,
    /// Pairs of link indices never checked for self-collision (a < b).
    pub disabled_pairs: BTreeSet<(usize, usize)>,
    /// Index of the tool link in the tree.
    pub tip: usize,
}

fn iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

fn urdf_err(path: &Path, msg: impl Into<String>) -> RobotError {
    RobotError::Urdf {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

/// Reads and parses a URDF file with urdf-rs.
pub fn read_urdf(path: &Path) -> Result<urdf_rs::Robot> {
    let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    urdf_rs::read_from_string(&text).map_err(|e| urdf_err(path, e.to_string()))
}

impl Robot {
    /// Loads `robot.toml` (or a folder holding it) and the URDF it names.
    pub fn load(path: &Path) -> Result<Self> {
        let config = RobotConfig::read(path)?;
        let urdf_path = config.urdf_path();
        let urdf = read_urdf(&urdf_path)?;
        Self::from_parts(config, urdf, &urdf_path)
    }

    /// Builds a robot from the texts of a robot.toml and a URDF (`config_path` locates the
    /// config for messages; the URDF is the one given, not the one the config names).
    pub fn from_strings(config: &str, urdf: &str, config_path: &Path) -> Result<Self> {
        let config = RobotConfig::parse(config, config_path)?;
        let urdf_path = config.urdf_path();
        let urdf =
            urdf_rs::read_from_string(urdf).map_err(|e| urdf_err(&urdf_path, e.to_string()))?;
        Self::from_parts(config, urdf, &urdf_path)
    }

    /// The MICO of this repository's `robots/mico`, built into the library (for running away
    /// from a checkout).
    pub fn builtin_mico() -> Result<Self> {
        let cfg_path = Path::new("<built-in>/robots/mico/robot.toml");
        let config = RobotConfig::parse(include_str!("../../../robots/mico/robot.toml"), cfg_path)?;
        let urdf_path = Path::new("<built-in>/robots/mico/mico.urdf");
        let urdf = urdf_rs::read_from_string(include_str!("../../../robots/mico/mico.urdf"))
            .map_err(|e| urdf_err(urdf_path, e.to_string()))?;
        Self::from_parts(config, urdf, urdf_path)
    }

    /// Builds the robot from a parsed configuration and URDF (`urdf_path` is for messages).
    pub fn from_parts(config: RobotConfig, urdf: urdf_rs::Robot, urdf_path: &Path) -> Result<Self> {
        check_urdf(&urdf, urdf_path)?;
        let cfg_path = config.path.clone();
        let links: Vec<&str> = urdf.links.iter().map(|l| l.name.as_str()).collect();
        let missing = |field: &str, name: &str| RobotError::MissingLink {
            path: cfg_path.clone(),
            field: field.into(),
            name: name.into(),
            available: links.join(", "),
        };
        let base = &config.robot.base_link;
        if !links.contains(&base.as_str()) {
            return Err(missing("robot.base_link", base));
        }
        let tip_name = &config.robot.tip_link;
        if !links.contains(&tip_name.as_str()) {
            return Err(missing("robot.tip_link", tip_name));
        }
        let unknown = |field: &str, name: &str, why: &str| RobotError::UnknownJoint {
            path: cfg_path.clone(),
            field: field.into(),
            name: name.into(),
            why: why.into(),
        };
        let by_name: BTreeMap<&str, &urdf_rs::Joint> =
            urdf.joints.iter().map(|j| (j.name.as_str(), j)).collect();
        let moving = |j: &urdf_rs::Joint| {
            matches!(
                j.joint_type,
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
            )
        };
        let mut index_of = BTreeMap::new();
        for (i, name) in config.robot.joints.iter().enumerate() {
            let field = format!("robot.joints[{i}]");
            let j = by_name
                .get(name.as_str())
                .ok_or_else(|| unknown(&field, name, "is not a joint of the URDF"))?;
            if !moving(j) {
                return Err(unknown(
                    &field,
                    name,
                    &format!(
                        "is a {:?} joint; planning joints must be revolute or continuous",
                        j.joint_type
                    ),
                ));
            }
            if index_of.insert(name.as_str(), i).is_some() {
                return Err(unknown(&field, name, "is listed twice"));
            }
        }
        for name in config.robot.held.keys() {
            let field = format!("robot.held.{name}");
            match by_name.get(name.as_str()) {
                None => return Err(unknown(&field, name, "is not a joint of the URDF")),
                Some(_) if index_of.contains_key(name.as_str()) => {
                    return Err(unknown(
                        &field,
                        name,
                        "is a planning joint and cannot be held",
                    ))
                }
                Some(_) => {}
            }
        }
        for name in config.acceleration_limits.keys() {
            if !index_of.contains_key(name.as_str()) {
                return Err(unknown(
                    &format!("acceleration_limits.{name}"),
                    name,
                    "is not one of robot.joints",
                ));
            }
        }

        // The tree below the base link, breadth first.
        let mut children: BTreeMap<&str, Vec<&urdf_rs::Joint>> = BTreeMap::new();
        for j in &urdf.joints {
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let mut tree = Tree {
            links: vec![TreeLink {
                name: base.clone(),
                joint: String::new(),
                parent: None,
                origin: Isometry3::identity(),
                motion: Motion::Fixed,
                source: Source::Held(0.0),
            }],
        };
        let mut k = 0;
        while k < tree.links.len() {
            let parent_name = tree.links[k].name.clone();
            for j in children.get(parent_name.as_str()).into_iter().flatten() {
                if tree.index(&j.child.link).is_some() {
                    return Err(urdf_err(
                        urdf_path,
                        format!("joint {}: link {:?} closes a cycle", j.name, j.child.link),
                    ));
                }
                let axis = Unit::try_new(Vector3::from(*j.axis.xyz), 1e-9)
                    .ok_or_else(|| urdf_err(urdf_path, format!("joint {}: zero axis", j.name)))?;
                let motion = match j.joint_type {
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        Motion::Revolute(axis)
                    }
                    urdf_rs::JointType::Prismatic => Motion::Prismatic(axis),
                    urdf_rs::JointType::Fixed => Motion::Fixed,
                    ref t => {
                        return Err(urdf_err(
                            urdf_path,
                            format!("joint {}: type {t:?} is not supported", j.name),
                        ))
                    }
                };
                let source = match index_of.get(j.name.as_str()) {
                    Some(&i) => Source::Planned(i),
                    None => Source::Held(config.robot.held.get(&j.name).copied().unwrap_or(0.0)),
                };
                tree.links.push(TreeLink {
                    name: j.child.link.clone(),
                    joint: j.name.clone(),
                    parent: Some(k),
                    origin: iso(&j.origin),
                    motion,
                    source,
                });
            }
            k += 1;
        }
        let tip = tree
            .index(tip_name)
            .ok_or_else(|| missing("robot.tip_link (not below robot.base_link)", tip_name))?;

        // The path base → tip, and the arm over it.
        let mut path = vec![tip];
        while let Some(p) = tree.links[*path.last().unwrap_or(&0)].parent {
            path.push(p);
        }
        path.reverse();
        let on_path: Vec<usize> = path
            .iter()
            .filter_map(|&l| match tree.links[l].source {
                Source::Planned(i) if tree.links[l].motion != Motion::Fixed => Some(i),
                _ => None,
            })
            .collect();
        if on_path != (0..config.robot.joints.len()).collect::<Vec<_>>() {
            let names: Vec<&str> = path
                .iter()
                .filter(|&&l| !tree.links[l].joint.is_empty())
                .map(|&l| tree.links[l].joint.as_str())
                .collect();
            return Err(RobotError::Config {
                path: cfg_path.clone(),
                msg: format!(
                    "robot.joints must be the moving joints from {base} to {tip_name}, in order; \
                     that path holds {}",
                    names.join(", ")
                ),
            });
        }
        let n = config.robot.joints.len();
        let mut arm = Arm {
            pre: Vec::with_capacity(n),
            axes: Vec::with_capacity(n),
            tip: Isometry3::identity(),
            lower: Vec::with_capacity(n),
            upper: Vec::with_capacity(n),
            continuous: Vec::with_capacity(n),
        };
        let mut acc = Isometry3::identity();
        for &l in path.iter().skip(1) {
            let link = &tree.links[l];
            match (link.motion, link.source) {
                (Motion::Revolute(axis), Source::Planned(i)) => {
                    let j = by_name[link.joint.as_str()];
                    arm.pre.push(acc * link.origin);
                    arm.axes.push(axis);
                    acc = Isometry3::identity();
                    let cont = matches!(j.joint_type, urdf_rs::JointType::Continuous);
                    let (lo, hi) = if cont {
                        (
                            config.robot.continuous_bounds[0],
                            config.robot.continuous_bounds[1],
                        )
                    } else {
                        (j.limit.lower, j.limit.upper)
                    };
                    debug_assert_eq!(i, arm.axes.len() - 1);
                    arm.lower.push(lo);
                    arm.upper.push(hi);
                    arm.continuous.push(cont);
                }
                (m, Source::Held(v)) => acc = acc * link.origin * m.at(v),
                (m, Source::Planned(_)) => acc = acc * link.origin * m.at(0.0),
            }
        }
        arm.tip = acc;

        let velocity_limits = config
            .robot
            .joints
            .iter()
            .map(|name| by_name[name.as_str()].limit.velocity)
            .collect::<Vec<_>>();
        for (name, v) in config.robot.joints.iter().zip(&velocity_limits) {
            if !(v.is_finite() && *v > 0.0) {
                return Err(urdf_err(
                    urdf_path,
                    format!("joint {name}: limit velocity = {v}: need a positive rad/s"),
                ));
            }
        }
        let acceleration_limits = config
            .robot
            .joints
            .iter()
            .map(|name| {
                config
                    .acceleration_limits
                    .get(name)
                    .copied()
                    .ok_or_else(|| RobotError::Config {
                        path: cfg_path.clone(),
                        msg: format!("acceleration_limits.{name} is missing (rad/s²)"),
                    })
            })
            .collect::<Result<Vec<_>>>()?;

        // Collision primitives.
        let mut shapes = Vec::new();
        for l in &urdf.links {
            let Some(li) = tree.index(&l.name) else {
                continue;
            };
            for c in &l.collision {
                let bad =
                    |what: &str| urdf_err(urdf_path, format!("link {}: collision {what}", l.name));
                let geometry = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => {
                        if size.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                            return Err(bad(&format!(
                                "box size {:?}: need positive sizes",
                                size.0
                            )));
                        }
                        LinkGeometry::Cuboid {
                            half: Vector3::from(size.0) * 0.5,
                        }
                    }
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        if !(*radius > 0.0 && *length > 0.0) {
                            return Err(bad("cylinder: need positive radius and length"));
                        }
                        LinkGeometry::Cylinder {
                            radius: *radius,
                            half_length: length / 2.0,
                        }
                    }
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        if !(*radius > 0.0 && *length >= 0.0) {
                            return Err(bad("capsule: need positive radius and length"));
                        }
                        LinkGeometry::Capsule {
                            radius: *radius,
                            half_length: length / 2.0,
                        }
                    }
                    urdf_rs::Geometry::Sphere { radius } => {
                        if *radius <= 0.0 {
                            return Err(bad("sphere: need a positive radius"));
                        }
                        LinkGeometry::Sphere { radius: *radius }
                    }
                    urdf_rs::Geometry::Mesh { filename, .. } => {
                        return Err(bad(&format!(
                            "mesh {filename:?}: collision meshes are not supported; \
                             approximate the link with boxes, cylinders, capsules or spheres"
                        )))
                    }
                };
                shapes.push(LinkShape {
                    link: li,
                    origin: iso(&c.origin),
                    geometry,
                });
            }
        }

        let mut disabled_pairs = BTreeSet::new();
        for (i, [a, b, _]) in config.self_collision.disabled.iter().enumerate() {
            let field = format!("self_collision.disabled[{i}]");
            let ia = tree.index(a).ok_or_else(|| missing(&field, a))?;
            let ib = tree.index(b).ok_or_else(|| missing(&field, b))?;
            disabled_pairs.insert((ia.min(ib), ia.max(ib)));
        }

        Ok(Robot {
            joint_names: config.robot.joints.clone(),
            config,
            urdf,
            tree,
            arm,
            velocity_limits,
            acceleration_limits,
            shapes,
            disabled_pairs,
            tip,
        })
    }

    /// The config file's path.
    pub fn config_path(&self) -> &PathBuf {
        &self.config.path
    }

    /// The tool link's name.
    pub fn tip_link(&self) -> &str {
        &self.config.robot.tip_link
    }

    /// A named configuration (`[named]`). Continuous joints keep the configured values, as the
    /// robot reports them (the MICO's Home has joint 1 at 4.80469, not −1.4785); a revolute
    /// joint configured outside its URDF limits is clamped to them (the MoveIt SRDF's Retract
    /// puts joint 3 at 0.4688, below the URDF's 0.6109).
    pub fn named(&self, name: &str) -> Result<Vec<f64>> {
        let q = self
            .config
            .named
            .get(name)
            .ok_or_else(|| RobotError::Value {
                what: format!("configuration {name:?}"),
                msg: format!(
                    "not in {} [named] (has: {})",
                    self.config.path.display(),
                    self.config
                        .named
                        .keys()
                        .cloned()
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })?;
        let mut q = q.clone();
        for (i, v) in q.iter_mut().enumerate() {
            if !self.arm.continuous.get(i).copied().unwrap_or(false) {
                *v = v.clamp(self.arm.lower[i], self.arm.upper[i]);
            }
        }
        Ok(q)
    }

    /// A k chain of the whole URDF (the reference model; k's nodes are not `Sync`, so it is
    /// built on demand).
    pub fn k_chain(&self) -> k::Chain<f64> {
        k::Chain::from(&self.urdf)
    }

    /// The tool pose by k's FK (the reference for [`Arm::fk`]).
    pub fn k_fk(&self, chain: &k::Chain<f64>, q: &[f64]) -> Option<Isometry3<f64>> {
        for (name, v) in self.joint_names.iter().zip(q) {
            chain.find(name)?.set_joint_position_unchecked(*v);
        }
        for (name, v) in &self.config.robot.held {
            chain.find(name)?.set_joint_position_unchecked(*v);
        }
        chain.update_transforms();
        let base = chain
            .find_link(&self.config.robot.base_link)?
            .world_transform()?;
        let tip = chain.find_link(self.tip_link())?.world_transform()?;
        Some(base.inverse() * tip)
    }
}

/// Structural checks that urdf-rs leaves to the user (and that k would panic on).
fn check_urdf(urdf: &urdf_rs::Robot, path: &Path) -> Result<()> {
    let mut links = BTreeSet::new();
    for l in &urdf.links {
        if !links.insert(l.name.as_str()) {
            return Err(urdf_err(
                path,
                format!("link {:?} is defined twice", l.name),
            ));
        }
    }
    let mut joints = BTreeSet::new();
    let mut has_parent = BTreeSet::new();
    for j in &urdf.joints {
        if !joints.insert(j.name.as_str()) {
            return Err(urdf_err(
                path,
                format!("joint {:?} is defined twice", j.name),
            ));
        }
        for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(l.as_str()) {
                return Err(urdf_err(
                    path,
                    format!("joint {:?}: {role} link {l:?} is not defined", j.name),
                ));
            }
        }
        if !has_parent.insert(j.child.link.as_str()) {
            return Err(urdf_err(
                path,
                format!("link {:?} is the child of two joints", j.child.link),
            ));
        }
        let finite = j
            .origin
            .xyz
            .iter()
            .chain(j.origin.rpy.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(urdf_err(
                path,
                format!("joint {:?}: origin is not finite", j.name),
            ));
        }
        if matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
        ) && !(j.limit.lower.is_finite()
            && j.limit.upper.is_finite()
            && j.limit.lower < j.limit.upper)
        {
            return Err(urdf_err(
                path,
                format!(
                    "joint {:?}: limit lower = {}, upper = {}: need lower < upper",
                    j.name, j.limit.lower, j.limit.upper
                ),
            ));
        }
        if let Some(m) = &j.mimic {
            return Err(urdf_err(
                path,
                format!(
                    "joint {:?}: mimic of {:?} is not supported",
                    j.name, m.joint
                ),
            ));
        }
    }
    Ok(())
}
