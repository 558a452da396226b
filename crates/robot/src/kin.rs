//! Fast forward kinematics: every link of the URDF tree ([`Tree`]), and the serial planning
//! chain from the base link to the tool ([`Arm`]) with its geometric Jacobian.
//!
//! Both are plain arrays of fixed transforms and joint axes, built once from the URDF's joints;
//! a query allocates nothing.

use nalgebra::{Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector3};

/// How a link's parent joint moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Fixed joint.
    Fixed,
    /// Revolute or continuous joint about this unit axis (in the child frame).
    Revolute(Unit<Vector3<f64>>),
    /// Prismatic joint along this unit axis.
    Prismatic(Unit<Vector3<f64>>),
}

impl Motion {
    /// The joint's own transform at position `q`.
    #[inline]
    pub fn at(&self, q: f64) -> Isometry3<f64> {
        match self {
            Motion::Fixed => Isometry3::identity(),
            Motion::Revolute(a) => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(a, q),
            ),
            Motion::Prismatic(a) => Isometry3::from_parts(
                Translation3::from(a.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// Where a moving joint's position comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// Index into the planning configuration.
    Planned(usize),
    /// A held value (fingers while planning; fixed joints use 0).
    Held(f64),
}

/// One link of the tree and the joint above it.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeLink {
    /// The link's name.
    pub name: String,
    /// The joint that carries it (empty for the base link).
    pub joint: String,
    /// Index of the parent link in [`Tree::links`]; `None` for the base link.
    pub parent: Option<usize>,
    /// The joint's origin in the parent link frame.
    pub origin: Isometry3<f64>,
    /// The joint's motion.
    pub motion: Motion,
    /// The joint's position source.
    pub source: Source,
}

impl TreeLink {
    /// Whether the joint above this link is fixed.
    pub fn joint_is_fixed(&self) -> bool {
        self.motion == Motion::Fixed
    }
}

/// Every link below the base link, parents before children.
#[derive(Debug, Clone, PartialEq)]
pub struct Tree {
    /// The links, in topological order; `links[0]` is the base link.
    pub links: Vec<TreeLink>,
}

impl Tree {
    /// The index of a link by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Writes the pose of every link in the base frame, at planning configuration `q`, into
    /// `out` (resized to the number of links).
    pub fn link_poses(&self, q: &[f64], out: &mut Vec<Isometry3<f64>>) {
        out.clear();
        for l in &self.links {
            let local = match l.motion {
                Motion::Fixed => l.origin,
                m => {
                    let v = match l.source {
                        Source::Planned(i) => q.get(i).copied().unwrap_or(0.0),
                        Source::Held(v) => v,
                    };
                    l.origin * m.at(v)
                }
            };
            let pose = match l.parent {
                Some(p) => out[p] * local,
                None => local,
            };
            out.push(pose);
        }
    }

    /// The gripper's fingers: the links of moving joints that are held while planning and whose
    /// parent is not (the proximal phalanges), and for every link the finger it rides with (its
    /// index into the first list).
    pub fn fingers(&self) -> (Vec<usize>, Vec<Option<usize>>) {
        let held = |i: usize| matches!(self.links[i].source, Source::Held(_));
        let mut owner: Vec<Option<usize>> = vec![None; self.links.len()];
        let mut roots = Vec::new();
        for i in 0..self.links.len() {
            let root = held(i)
                && self.links[i].motion != Motion::Fixed
                && self.links[i].parent.is_some_and(|p| !held(p));
            if root {
                owner[i] = Some(roots.len());
                roots.push(i);
            } else if let Some(p) = self.links[i].parent {
                if held(i) || self.links[i].motion == Motion::Fixed {
                    owner[i] = owner[p];
                }
            }
        }
        (roots, owner)
    }

    /// [`Tree::link_poses`] with the fingers `roots` (the first list of [`Tree::fingers`]) at
    /// `finger_angles`, rad, instead of their held values (a finger without an angle: 0).
    pub fn link_poses_with_fingers(
        &self,
        q: &[f64],
        roots: &[usize],
        finger_angles: &[f64],
        out: &mut Vec<Isometry3<f64>>,
    ) {
        out.clear();
        for (i, l) in self.links.iter().enumerate() {
            let v = match roots.iter().position(|&r| r == i) {
                Some(k) => finger_angles.get(k).copied().unwrap_or(0.0),
                None => match l.source {
                    Source::Planned(j) => q.get(j).copied().unwrap_or(0.0),
                    Source::Held(v) => v,
                },
            };
            let local = l.origin * l.motion.at(v);
            let pose = match l.parent {
                Some(p) => out[p] * local,
                None => local,
            };
            out.push(pose);
        }
    }
}

/// The serial chain from the base link to the tool link over the planning joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    /// Fixed transform from the previous joint's frame (or the base) to joint i's frame.
    pub pre: Vec<Isometry3<f64>>,
    /// Joint i's axis in its own frame.
    pub axes: Vec<Unit<Vector3<f64>>>,
    /// Fixed transform from the last joint's frame to the tool frame.
    pub tip: Isometry3<f64>,
    /// Lower position bound per joint (continuous joints: the configured bound).
    pub lower: Vec<f64>,
    /// Upper position bound per joint.
    pub upper: Vec<f64>,
    /// Whether joint i is continuous (wraps).
    pub continuous: Vec<bool>,
}

impl Arm {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.axes.len()
    }

    /// The tool pose in the base frame.
    #[inline]
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        for ((pre, axis), &qi) in self.pre.iter().zip(&self.axes).zip(q) {
            t = t * pre * UnitQuaternion::from_axis_angle(axis, qi);
        }
        t * self.tip
    }

    /// The tool pose and the geometric Jacobian in the base frame (rows: linear velocity of the
    /// tool origin, then angular velocity), written into `jac` (6 × dof).
    pub fn fk_jacobian(&self, q: &[f64], jac: &mut Matrix6xX<f64>) -> Isometry3<f64> {
        let n = self.dof();
        let mut frames = [(Vector3::zeros(), Vector3::zeros()); 16];
        let mut t = Isometry3::identity();
        for i in 0..n {
            t *= self.pre[i];
            frames[i] = (t.translation.vector, t.rotation * self.axes[i].into_inner());
            t *= UnitQuaternion::from_axis_angle(&self.axes[i], q[i]);
        }
        let tool = t * self.tip;
        let pe = tool.translation.vector;
        for (i, (p, z)) in frames.iter().take(n).enumerate() {
            let v = z.cross(&(pe - p));
            for r in 0..3 {
                jac[(r, i)] = v[r];
                jac[(r + 3, i)] = z[r];
            }
        }
        tool
    }

    /// Puts `q` inside the bounds: continuous joints wrap, the others clamp.
    #[inline]
    pub fn enforce_limits(&self, q: &mut [f64]) {
        for i in 0..q.len().min(self.dof()) {
            let (lo, hi) = (self.lower[i], self.upper[i]);
            if self.continuous[i] && hi - lo >= std::f64::consts::TAU - 1e-12 {
                let tau = std::f64::consts::TAU;
                q[i] = lo + (q[i] - lo).rem_euclid(tau);
            } else {
                q[i] = q[i].clamp(lo, hi);
            }
        }
    }

    /// Whether `q` is within the joint limits (with `tol` slack). A continuous joint has none:
    /// any finite value is within them (its configured bounds are for sampling and IK).
    pub fn within_limits(&self, q: &[f64], tol: f64) -> bool {
        q.len() == self.dof()
            && q.iter()
                .enumerate()
                .all(|(i, &v)| self.within_limits_at(i, v, tol))
    }

    /// Whether joint `i` at `v` is within its limits (with `tol` slack): [`Self::within_limits`]
    /// for one joint, to name the joint at fault.
    pub fn within_limits_at(&self, i: usize, v: f64, tol: f64) -> bool {
        v.is_finite()
            && (self.continuous[i] || (v >= self.lower[i] - tol && v <= self.upper[i] + tol))
    }

    /// `q` with every continuous joint turned by whole turns to lie within π of `reference`
    /// (the same configuration, reached the short way round from `reference`).
    pub fn nearest_turn(&self, q: &[f64], reference: &[f64]) -> Vec<f64> {
        let tau = std::f64::consts::TAU;
        q.iter()
            .enumerate()
            .map(|(i, &v)| match (self.continuous.get(i), reference.get(i)) {
                (Some(true), Some(r)) => v + tau * ((r - v) / tau).round(),
                _ => v,
            })
            .collect()
    }

    /// Makes a path continuous: every continuous joint of every point after the first is turned
    /// by whole turns to lie within π of the point before it (no 2π jumps).
    pub fn unwrap_path(&self, path: &mut [Vec<f64>]) {
        for k in 1..path.len() {
            let (done, rest) = path.split_at_mut(k);
            rest[0] = self.nearest_turn(&rest[0], &done[k - 1]);
        }
    }

    /// The midpoint of the bounds (for the MICO: the stretched vertical arm).
    pub fn mid(&self) -> Vec<f64> {
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(a, b)| 0.5 * (a + b))
            .collect()
    }
}
