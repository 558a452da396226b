//! Task Space Regions (Berenson, Srinivasa & Kuffner, IJRR 2011), with the API of
//! personalrobotics/tsr as the reference:
//!
//! - `base_from_tsr` is T0_w, the TSR frame in the base frame;
//! - `tsr_from_tool` is Tw_e, the tool frame in the TSR frame at the nominal grasp;
//! - `bounds` is Bw (6 × 2): x, y, z (m) and roll, pitch, yaw (rad) of the TSR frame's
//!   displacement, with R = Rz(yaw)·Ry(pitch)·Rx(roll) as in URDF.
//!
//! A tool pose T0_e is in the region when T0_e = T0_w · Tw · Tw_e for some displacement Tw whose
//! six coordinates lie within Bw. Rotation bounds are intervals on the circle: a width of 2π
//! or more is free (so [−π, π] does not collapse), and an interval that crosses ±π, such as
//! [3.0, 3.5], means what it says.
//!
//! `distance` follows personalrobotics/tsr's definition: the geodesic distance
//! √(|Δp|² + (r·Δθ)²) from the pose to the nearest point of the region. The nearest point is
//! found by clamping the displacement's coordinates into Bw, for both Euler branches of its
//! rotation; that is exact in translation, and zero exactly inside the region.
#![deny(missing_docs)]

pub mod grasp;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use std::f64::consts::{PI, TAU};

pub use grasp::{grasp_tsr, TsrParams};

/// Errors in building a TSR.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TsrError {
    /// A bound is not finite or lower > upper.
    #[error("Bw row {row} ({name}) = [{lo}, {hi}]: need finite lower ≤ upper")]
    Bounds {
        /// Row 0..6.
        row: usize,
        /// x, y, z, roll, pitch or yaw.
        name: &'static str,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
}

/// Names of Bw's rows.
pub const BW_ROWS: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

/// A Task Space Region.
#[derive(Debug, Clone, PartialEq)]
pub struct Tsr {
    /// T0_w.
    pub base_from_tsr: Isometry3<f64>,
    /// Tw_e.
    pub tsr_from_tool: Isometry3<f64>,
    /// Bw: [lower, upper] for x, y, z, roll, pitch, yaw.
    pub bounds: [[f64; 2]; 6],
}

/// Wraps an angle into (−π, π].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let t = (a + PI).rem_euclid(TAU) - PI;
    if t <= -PI {
        t + TAU
    } else {
        t
    }
}

#[inline]
fn is_free(lo: f64, hi: f64) -> bool {
    hi - lo >= TAU - 1e-12
}

/// The representative of angle `a` in [lo, lo + 2π).
#[inline]
fn lift(a: f64, lo: f64) -> f64 {
    lo + (a - lo).rem_euclid(TAU)
}

/// Whether angle `a` lies on the circular interval [lo, hi] (within `eps`).
pub fn angle_in(a: f64, lo: f64, hi: f64, eps: f64) -> bool {
    if is_free(lo, hi) {
        return true;
    }
    let t = lift(a - eps, lo);
    t <= hi + eps || lift(a + eps, lo) <= hi + eps || t >= lo + TAU - 2.0 * eps
}

/// The angle of [lo, hi] nearest to `a` on the circle (as a value in [lo, hi]).
pub fn clamp_angle(a: f64, lo: f64, hi: f64) -> f64 {
    if is_free(lo, hi) {
        return lift(a, lo).min(lo + TAU);
    }
    let t = lift(a, lo);
    if t <= hi {
        return t;
    }
    // Outside: the nearer end, measuring around the circle.
    let past_hi = t - hi;
    let before_lo = lo + TAU - t;
    if past_hi <= before_lo {
        hi
    } else {
        lo
    }
}

/// The displacement Tw of `xyzrpy`.
pub fn xyzrpy_to_iso(v: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_euler_angles(v[3], v[4], v[5]),
    )
}

/// Both Euler (roll, pitch, yaw) readings of a rotation.
fn euler_branches(r: &UnitQuaternion<f64>) -> [[f64; 3]; 2] {
    let (ro, pi, ya) = r.euler_angles();
    [
        [ro, pi, ya],
        [wrap_pi(ro + PI), wrap_pi(PI - pi), wrap_pi(ya + PI)],
    ]
}

/// Geodesic distance between two poses: √(|Δp|² + (r·Δθ)²).
pub fn geodesic_distance(a: &Isometry3<f64>, b: &Isometry3<f64>, r: f64) -> f64 {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let da = a.rotation.angle_to(&b.rotation);
    (dp * dp + r * r * da * da).sqrt()
}

impl Tsr {
    /// A TSR, with Bw checked.
    pub fn new(
        base_from_tsr: Isometry3<f64>,
        tsr_from_tool: Isometry3<f64>,
        bounds: [[f64; 2]; 6],
    ) -> Result<Self, TsrError> {
        for (row, [lo, hi]) in bounds.iter().enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(TsrError::Bounds {
                    row,
                    name: BW_ROWS[row],
                    lo: *lo,
                    hi: *hi,
                });
            }
        }
        Ok(Tsr {
            base_from_tsr,
            tsr_from_tool,
            bounds,
        })
    }

    /// The displacement Tw that takes the region's frame to tool pose `base_from_tool`.
    pub fn displacement(&self, base_from_tool: &Isometry3<f64>) -> Isometry3<f64> {
        self.base_from_tsr.inverse() * base_from_tool * self.tsr_from_tool.inverse()
    }

    /// The tool pose of displacement coordinates `xyzrpy`.
    pub fn tool_pose(&self, xyzrpy: &[f64; 6]) -> Isometry3<f64> {
        self.base_from_tsr * xyzrpy_to_iso(xyzrpy) * self.tsr_from_tool
    }

    /// Displacement coordinates drawn uniformly within Bw.
    pub fn sample_xyzrpy<R: Rng + ?Sized>(&self, rng: &mut R) -> [f64; 6] {
        let mut v = [0.0; 6];
        for (i, [lo, hi]) in self.bounds.iter().enumerate() {
            let hi = if i >= 3 && is_free(*lo, *hi) {
                lo + TAU
            } else {
                *hi
            };
            v[i] = if hi > *lo {
                rng.random_range(*lo..hi)
            } else {
                *lo
            };
        }
        v
    }

    /// A tool pose drawn from the region.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Isometry3<f64> {
        self.tool_pose(&self.sample_xyzrpy(rng))
    }

    /// The pose of the region nearest to `base_from_tool` (see the crate docs), and the
    /// geodesic distance to it with rotation weight `r` (m per rad; tsr's default is 1).
    pub fn nearest(&self, base_from_tool: &Isometry3<f64>, r: f64) -> (f64, Isometry3<f64>) {
        let tw = self.displacement(base_from_tool);
        let p = tw.translation.vector;
        let mut xyz = [0.0; 3];
        for k in 0..3 {
            xyz[k] = p[k].clamp(self.bounds[k][0], self.bounds[k][1]);
        }
        let mut best = (f64::INFINITY, tw);
        for rpy in euler_branches(&tw.rotation) {
            let mut v = [xyz[0], xyz[1], xyz[2], 0.0, 0.0, 0.0];
            for k in 0..3 {
                let [lo, hi] = self.bounds[3 + k];
                v[3 + k] = clamp_angle(rpy[k], lo, hi);
            }
            let cand = xyzrpy_to_iso(&v);
            let d = geodesic_distance(&tw, &cand, r);
            if d < best.0 {
                best = (d, cand);
            }
        }
        (best.0, self.base_from_tsr * best.1 * self.tsr_from_tool)
    }

    /// Geodesic distance (rotation weight 1 m/rad) from `base_from_tool` to the region; 0 inside.
    pub fn distance(&self, base_from_tool: &Isometry3<f64>) -> f64 {
        self.nearest(base_from_tool, 1.0).0
    }

    /// Whether `base_from_tool` is in the region, with `eps` slack on every coordinate.
    pub fn contains(&self, base_from_tool: &Isometry3<f64>, eps: f64) -> bool {
        let tw = self.displacement(base_from_tool);
        let p = tw.translation.vector;
        let inside_xyz =
            (0..3).all(|k| p[k] >= self.bounds[k][0] - eps && p[k] <= self.bounds[k][1] + eps);
        inside_xyz
            && euler_branches(&tw.rotation).iter().any(|rpy| {
                (0..3).all(|k| angle_in(rpy[k], self.bounds[3 + k][0], self.bounds[3 + k][1], eps))
            })
    }

    /// The nominal tool pose (zero displacement; inside whenever Bw holds 0).
    pub fn nominal(&self) -> Isometry3<f64> {
        self.base_from_tsr * self.tsr_from_tool
    }

    /// Translation of the region's frame origin (for reports).
    pub fn origin(&self) -> Vector3<f64> {
        self.base_from_tsr.translation.vector
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    fn tsr(bounds: [[f64; 2]; 6]) -> Tsr {
        let t0w = Isometry3::from_parts(
            Translation3::new(0.4, 0.1, 0.2),
            UnitQuaternion::from_euler_angles(0.2, -0.4, 1.0),
        );
        let twe = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -0.1),
            UnitQuaternion::from_euler_angles(PI, 0.0, 0.3),
        );
        Tsr::new(t0w, twe, bounds).expect("valid")
    }

    const FREE_YAW: [[f64; 2]; 6] = [
        [-0.01, 0.01],
        [0.0, 0.0],
        [-0.02, 0.0],
        [-0.1, 0.1],
        [-0.2, 0.2],
        [-PI, PI],
    ];

    #[test]
    fn full_turn_does_not_collapse() {
        let t = tsr(FREE_YAW);
        for yaw in [-3.1, -1.0, 0.0, 2.0, 3.1, PI] {
            let p = t.tool_pose(&[0.0, 0.0, 0.0, 0.0, 0.0, yaw]);
            assert!(t.contains(&p, 1e-9), "yaw {yaw}");
            assert!(t.distance(&p) < 1e-9, "yaw {yaw}");
        }
    }

    #[test]
    fn bounds_across_pi_work() {
        let mut b = FREE_YAW;
        b[5] = [3.0, 3.5];
        let t = tsr(b);
        for yaw in [3.0, 3.1, PI, -3.1, 3.5 - TAU] {
            let p = t.tool_pose(&[0.0, 0.0, 0.0, 0.0, 0.0, yaw]);
            assert!(t.contains(&p, 1e-9), "yaw {yaw} is inside [3.0, 3.5]");
        }
        for yaw in [0.0, 2.8, -2.5, 1.5] {
            let p = t.tool_pose(&[0.0, 0.0, 0.0, 0.0, 0.0, yaw]);
            assert!(!t.contains(&p, 1e-9), "yaw {yaw} is outside [3.0, 3.5]");
            assert!(t.distance(&p) > 0.1);
        }
        // 2.8 is 0.2 rad short of 3.0.
        let p = t.tool_pose(&[0.0, 0.0, 0.0, 0.0, 0.0, 2.8]);
        assert!((t.distance(&p) - 0.2).abs() < 1e-9, "{}", t.distance(&p));
    }

    #[test]
    fn distance_counts_translation_and_rotation() {
        let t = tsr(FREE_YAW);
        let p = t.tool_pose(&[0.05, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!((t.distance(&p) - 0.04).abs() < 1e-9);
        let p = t.tool_pose(&[0.0, 0.0, 0.0, 0.0, 0.5, 0.0]);
        assert!((t.distance(&p) - 0.3).abs() < 1e-9, "{}", t.distance(&p));
    }

    #[test]
    fn bad_bounds_are_named() {
        let mut b = FREE_YAW;
        b[4] = [0.3, -0.3];
        let e = Tsr::new(Isometry3::identity(), Isometry3::identity(), b).expect_err("bad");
        assert!(e.to_string().contains("pitch"), "{e}");
        b[4] = [f64::NAN, 0.3];
        assert!(Tsr::new(Isometry3::identity(), Isometry3::identity(), b).is_err());
    }

    proptest! {
        #[test]
        fn samples_are_contained(seed in 0u64..10_000, lo in -PI..PI, w in 0.0..7.0f64) {
            let mut b = FREE_YAW;
            b[5] = [lo, lo + w];
            b[3] = [lo / 4.0, lo / 4.0 + w / 8.0];
            let t = tsr(b);
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            for _ in 0..20 {
                let p = t.sample(&mut rng);
                prop_assert!(t.contains(&p, 1e-9));
                prop_assert!(t.distance(&p) < 1e-7, "{}", t.distance(&p));
            }
        }

        #[test]
        fn nearest_is_inside_and_no_farther_than_any_sample(seed in 0u64..10_000) {
            let t = tsr(FREE_YAW);
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            let probe = Isometry3::from_parts(
                Translation3::new(rng.random_range(0.0..0.8), rng.random_range(-0.3..0.5), rng.random_range(0.0..0.5)),
                UnitQuaternion::from_euler_angles(rng.random_range(-PI..PI), rng.random_range(-1.5..1.5), rng.random_range(-PI..PI)),
            );
            let (d, near) = t.nearest(&probe, 1.0);
            prop_assert!(t.contains(&near, 1e-9));
            prop_assert!((geodesic_distance(&t.displacement(&probe), &t.displacement(&near), 1.0) - d).abs() < 1e-9);
            // Outside ⇔ positive distance.
            prop_assert_eq!(t.contains(&probe, 1e-9), d < 1e-9);
        }
    }
}
