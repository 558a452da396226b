//! Grasp robustness (beyond the paper): the friction a two-finger grasp needs to hold its
//! primitive against gravity.
//!
//! The pads are flat, and span [`PAD_LENGTH`] back from the fingertips along the approach; they
//! touch the primitive where its surface is tangent to them, so the closing line is the one of
//! that span that meets the primitive most squarely (sampled every 5 mm). Where that line enters
//! and leaves the primitive, the surface normals n₁, n₂ make angles θᵢ with the closing axis. Each pad pushes with the grip force F along the closing axis,
//! so the contact carries a normal force F cos θᵢ and a tangential force F sin θᵢ that squeezes
//! the object out; gravity adds m g / 2 per contact. The grasp holds when the friction cone
//! contains both:
//!
//! μ_required = maxᵢ (F sin θᵢ + m g / 2) / (F cos θᵢ)
//!
//! (the two tangential loads added in magnitude, the conservative case). A closing line that
//! misses the primitive, or meets it at θ ≥ 80°, needs μ = ∞. The mass is the primitive's volume
//! at [`DENSITY`]; the grip force is [`Gripper::grip_force`].

use crate::{Grasp, Gripper};
use nalgebra::{Point3, Vector3};
use primgrasp_shape::classify::{Primitive, Shape};

/// How far the pads reach back from the fingertips along the approach, m (the MICO's distal
/// phalanx is 44 mm long, sheet §4; its inner face is flat over about 30 mm of it).
pub const PAD_LENGTH: f64 = 0.03;
/// The density used for a primitive's mass, kg/m³ (between a full can's 1000 and a cereal
/// box's 150).
pub const DENSITY: f64 = 500.0;
/// Standard gravity, m/s².
pub const G: f64 = 9.81;

impl Gripper {
    /// The grip force each pad presses with, N: the finger torque over the lever from the
    /// knuckle to the pads' centre (0.6 of the finger length).
    pub fn grip_force(&self) -> f64 {
        self.finger_torque / (0.6 * self.finger_length).max(1e-3)
    }
}

/// The friction coefficient `grasp` needs to hold `shape` (f64::INFINITY: it cannot).
pub fn mu_required(grasp: &Grasp, shape: &Shape, gripper: &Gripper) -> f64 {
    let pose = grasp.base_from_tool;
    let x = pose.rotation * Vector3::x();
    let z = pose.rotation * Vector3::z();
    let f = gripper.grip_force();
    (0..=6)
        .map(|k| {
            let c = grasp.g_p_prime - z * (PAD_LENGTH * k as f64 / 6.0);
            line_mu(&shape.primitive, &c, &x, f)
        })
        .fold(f64::INFINITY, f64::min)
}

/// μ_required for the closing line `c + t x` with grip force `f`.
fn line_mu(p: &Primitive, c: &Point3<f64>, x: &Vector3<f64>, f: f64) -> f64 {
    let Some((n1, n2, volume)) = crossing(p, c, x) else {
        return f64::INFINITY;
    };
    let weight = DENSITY * volume * G;
    let mut worst: f64 = 0.0;
    for n in [n1, n2] {
        let cos = n.dot(x).abs().min(1.0);
        if cos < 10f64.to_radians().sin() {
            return f64::INFINITY;
        }
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        worst = worst.max((f * sin + weight / 2.0) / (f * cos));
    }
    worst
}

/// The surface normals where the line `c + t x` enters and leaves the primitive, and its
/// volume; None when the line misses it.
fn crossing(
    p: &Primitive,
    c: &Point3<f64>,
    x: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    match p {
        Primitive::Sphere(s) => {
            let d = c - s.center;
            let b = d.dot(x);
            let disc = b * b - (d.norm_squared() - s.radius * s.radius);
            if disc <= 0.0 {
                return None;
            }
            let r = disc.sqrt();
            let (p1, p2) = (c + x * (-b - r), c + x * (-b + r));
            let v = 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3);
            Some(((p1 - s.center).normalize(), (p2 - s.center).normalize(), v))
        }
        Primitive::Cylinder {
            cylinder,
            centroid,
            height,
            ..
        } => {
            let a = cylinder.axis.normalize();
            let r = cylinder.radius;
            let v = std::f64::consts::PI * r * r * height;
            // In the axis frame: radial components of the start and direction.
            let d = c - centroid;
            let (d_ax, x_ax) = (d.dot(&a), x.dot(&a));
            let (d_r, x_r) = (d - a * d_ax, x - a * x_ax);
            let half = height / 2.0;
            let mut hits: Vec<(f64, Vector3<f64>)> = Vec::new();
            let qa = x_r.norm_squared();
            if qa > 1e-12 {
                let qb = d_r.dot(&x_r);
                let disc = qb * qb - qa * (d_r.norm_squared() - r * r);
                if disc > 0.0 {
                    for t in [(-qb - disc.sqrt()) / qa, (-qb + disc.sqrt()) / qa] {
                        let along = d_ax + t * x_ax;
                        if along.abs() <= half {
                            hits.push((t, (d_r + x_r * t).normalize()));
                        }
                    }
                }
            }
            if x_ax.abs() > 1e-9 {
                for (cap, n) in [(half, a), (-half, -a)] {
                    let t = (cap - d_ax) / x_ax;
                    if (d_r + x_r * t).norm() <= r {
                        hits.push((t, n));
                    }
                }
            }
            hits.sort_by(|p, q| p.0.total_cmp(&q.0));
            match (hits.first(), hits.last()) {
                (Some(a), Some(b)) if hits.len() >= 2 => Some((a.1, b.1, v)),
                _ => None,
            }
        }
        Primitive::Box {
            centroid,
            v0,
            v1,
            extents,
            ..
        } => {
            let axes = [*v0, *v1, Vector3::z()];
            let half = extents / 2.0;
            let d = c - centroid;
            let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
            let (mut n_in, mut n_out) = (Vector3::zeros(), Vector3::zeros());
            for (k, ax) in axes.iter().enumerate() {
                let (o, dir) = (d.dot(ax), x.dot(ax));
                if dir.abs() < 1e-12 {
                    if o.abs() > half[k] {
                        return None;
                    }
                    continue;
                }
                let (mut t0, mut t1) = ((-half[k] - o) / dir, (half[k] - o) / dir);
                let (mut n0, mut n1) = (-*ax, *ax);
                if t0 > t1 {
                    std::mem::swap(&mut t0, &mut t1);
                    std::mem::swap(&mut n0, &mut n1);
                }
                if t0 > t_in {
                    t_in = t0;
                    n_in = n0;
                }
                if t1 < t_out {
                    t_out = t1;
                    n_out = n1;
                }
            }
            (t_in < t_out).then_some((n_in, n_out, extents.x * extents.y * extents.z))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{grasps, DepthRule};
    use primgrasp_shape::fit::Cylinder;
    use primgrasp_shape::variation::PrimitiveKind;

    fn cylinder(upright: bool, r: f64, h: f64) -> Shape {
        let (axis, c) = if upright {
            (Vector3::z(), Point3::new(0.45, 0.0, h / 2.0))
        } else {
            (Vector3::y(), Point3::new(0.45, 0.0, r))
        };
        Shape {
            kind: PrimitiveKind::Cylinder,
            delta: 0.0,
            table_one: PrimitiveKind::Cylinder,
            primitive: Primitive::Cylinder {
                cylinder: Cylinder {
                    point: c,
                    axis,
                    radius: r,
                },
                centroid: c,
                height: h,
                upright,
                protrusion: None,
            },
            scores: [None; 3],
            cylinder_fit: None,
        }
    }

    #[test]
    fn a_grasp_through_the_axis_needs_only_the_friction_that_carries_the_weight() {
        let g = Gripper::MICO;
        let s = cylinder(true, 0.033, 0.10);
        let side = grasps(&s, &g)
            .into_iter()
            .find(|x| x.label == "side")
            .unwrap();
        let mu = mu_required(&side, &s, &g);
        // θ = 0: μ = m g / (2 F).
        let m = DENSITY * std::f64::consts::PI * 0.033f64.powi(2) * 0.10;
        let want = m * G / (2.0 * g.grip_force());
        assert!((mu - want).abs() < 1e-6, "{mu} vs {want}");
    }

    #[test]
    fn the_papers_shallow_lying_grasp_needs_more_friction_than_the_deep_one() {
        let s = cylinder(false, 0.045, 0.16);
        let deep = Gripper::MICO;
        let paper = Gripper {
            depth_rule: DepthRule::Paper,
            ..Gripper::MICO
        };
        let at = |g: &Gripper| {
            let x = grasps(&s, g)
                .into_iter()
                .find(|x| x.label == "top-lateral")
                .unwrap();
            mu_required(&x, &s, g)
        };
        // The paper's fingertips stop 1.5 cm above the axis of a 4.5 cm cylinder.
        assert!(
            at(&paper) > at(&deep) + 0.25,
            "{} vs {}",
            at(&paper),
            at(&deep)
        );
        // The paper's pads end 1.5 cm above the axis: the nearest they meet the surface is at
        // θ = asin(1.5 / 4.5) = 19.5°, tan θ = 0.35.
        assert!(at(&paper) > 0.35, "{}", at(&paper));
    }

    #[test]
    fn a_closing_line_above_the_object_cannot_hold() {
        let g = Gripper::MICO;
        let s = cylinder(true, 0.033, 0.10);
        let mut top = grasps(&s, &g)
            .into_iter()
            .find(|x| x.label == "top")
            .unwrap();
        top.g_p_prime.z += 0.05;
        assert_eq!(mu_required(&top, &s, &g), f64::INFINITY);
    }
}
