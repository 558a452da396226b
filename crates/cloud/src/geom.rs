//! Small geometry kernels shared by every stage: a closed-form symmetric 3×3 eigensolver,
//! covariance accumulation and least-squares plane fitting.

use nalgebra::{Matrix3, Point3, Vector3};

/// Eigen-decomposition of a symmetric 3×3 matrix: eigenvalues ascending, and the matching unit
/// eigenvectors as columns (a right-handed frame).
#[derive(Debug, Clone, Copy)]
pub struct SymEigen3 {
    /// λ0 ≤ λ1 ≤ λ2.
    pub values: [f64; 3],
    /// Column j is the eigenvector of `values[j]`.
    pub vectors: Matrix3<f64>,
}

/// Closed-form eigen-decomposition of a symmetric 3×3 matrix (the trigonometric solution of the
/// characteristic cubic, then eigenvectors from cross products of the rows of `A − λI`).
pub fn sym3_eigen(a: &Matrix3<f64>) -> SymEigen3 {
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if scale.is_nan() || scale <= 0.0 || !scale.is_finite() {
        return SymEigen3 {
            values: [0.0; 3],
            vectors: Matrix3::identity(),
        };
    }
    let m = a / scale;
    let p1 = m[(0, 1)].powi(2) + m[(0, 2)].powi(2) + m[(1, 2)].powi(2);
    let q = m.trace() / 3.0;
    let mut vals = if p1 <= 1e-30 {
        let mut d = [m[(0, 0)], m[(1, 1)], m[(2, 2)]];
        d.sort_by(|x, y| x.total_cmp(y));
        d
    } else {
        let p2 =
            (m[(0, 0)] - q).powi(2) + (m[(1, 1)] - q).powi(2) + (m[(2, 2)] - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let b = (m - Matrix3::identity() * q) / p;
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        let e2 = q + 2.0 * p * phi.cos();
        let e0 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
        let e1 = 3.0 * q - e0 - e2;
        [e0, e1, e2]
    };
    vals.sort_by(|x, y| x.total_cmp(y));
    let v0 = null_vector(&m, vals[0]);
    let v2 = {
        let c = null_vector(&m, vals[2]);
        let c = c - v0 * v0.dot(&c);
        if c.norm() > 1e-6 {
            c.normalize()
        } else {
            any_perpendicular(&v0)
        }
    };
    let v1 = v2.cross(&v0);
    SymEigen3 {
        values: [vals[0] * scale, vals[1] * scale, vals[2] * scale],
        vectors: Matrix3::from_columns(&[v0, v1, v2]),
    }
}

fn null_vector(m: &Matrix3<f64>, l: f64) -> Vector3<f64> {
    let s = m - Matrix3::identity() * l;
    let r0 = s.row(0).transpose();
    let r1 = s.row(1).transpose();
    let r2 = s.row(2).transpose();
    let c = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = c
        .iter()
        .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
        .copied()
        .unwrap_or_else(Vector3::z);
    let n = best.norm();
    if n > 1e-20 {
        best / n
    } else {
        // A double or triple eigenvalue: any vector orthogonal to a non-zero row will do.
        let row = [r0, r1, r2]
            .into_iter()
            .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
            .unwrap_or_else(Vector3::x);
        if row.norm() > 1e-20 {
            any_perpendicular(&row.normalize())
        } else {
            Vector3::z()
        }
    }
}

/// A unit vector perpendicular to the unit vector `v`.
pub fn any_perpendicular(v: &Vector3<f64>) -> Vector3<f64> {
    let a = if v.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    v.cross(&a).normalize()
}

/// Running sums for a mean and covariance.
#[derive(Debug, Clone, Copy, Default)]
pub struct Moments {
    n: f64,
    s: Vector3<f64>,
    /// Σ w dᵢdⱼ, upper triangle: xx, xy, xz, yy, yz, zz.
    ss: [f64; 6],
    origin: Vector3<f64>,
}

impl Moments {
    /// Sums taken relative to `origin` (a nearby point), which keeps them well-conditioned.
    pub fn with_origin(origin: Point3<f64>) -> Self {
        Self {
            origin: origin.coords,
            ..Self::default()
        }
    }
    /// Adds a point with weight `w`.
    #[inline]
    pub fn add(&mut self, p: &Point3<f64>, w: f64) {
        let d = p.coords - self.origin;
        self.n += w;
        self.s += d * w;
        // (dᵢ·dⱼ)·w per entry, as the full outer product computes it: the same bits, half
        // the work.
        let (x, y, z) = (d.x, d.y, d.z);
        self.ss[0] += x * x * w;
        self.ss[1] += x * y * w;
        self.ss[2] += x * z * w;
        self.ss[3] += y * y * w;
        self.ss[4] += y * z * w;
        self.ss[5] += z * z * w;
    }
    /// Total weight.
    pub fn weight(&self) -> f64 {
        self.n
    }
    /// The weighted mean.
    pub fn mean(&self) -> Point3<f64> {
        Point3::from(self.origin + self.s / self.n)
    }
    /// The weighted covariance (divided by the total weight).
    pub fn covariance(&self) -> Matrix3<f64> {
        let m = self.s / self.n;
        let [xx, xy, xz, yy, yz, zz] = self.ss;
        let ss = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        ss / self.n - m * m.transpose()
    }
}

/// A plane `n · p + d = 0` with unit normal `n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset.
    pub d: f64,
}

impl Plane {
    /// The plane through three points, if they are not collinear.
    pub fn from_points(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Option<Self> {
        let n = (b - a).cross(&(c - a));
        let l = n.norm();
        (l > 1e-12).then(|| {
            let normal = n / l;
            Self {
                normal,
                d: -normal.dot(&a.coords),
            }
        })
    }
    /// Signed distance of `p`.
    #[inline]
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) + self.d
    }
    /// The same plane with its normal flipped.
    pub fn flipped(&self) -> Self {
        Self {
            normal: -self.normal,
            d: -self.d,
        }
    }
    /// Least-squares plane of points (total least squares: through the centroid, normal along
    /// the smallest principal axis). `None` for fewer than three points.
    pub fn fit<P: std::borrow::Borrow<Point3<f64>>>(
        points: impl IntoIterator<Item = P>,
    ) -> Option<(Self, SymEigen3)> {
        let mut it = points.into_iter().peekable();
        let first = *it.peek()?.borrow();
        let mut m = Moments::with_origin(first);
        for p in it {
            m.add(p.borrow(), 1.0);
        }
        if m.weight() < 3.0 {
            return None;
        }
        let e = sym3_eigen(&m.covariance());
        let normal = e.vectors.column(0).into_owned();
        let c = m.mean();
        Some((
            Self {
                normal,
                d: -normal.dot(&c.coords),
            },
            e,
        ))
    }
}

/// e^(−x) for x ≥ 0 (relative error below 1e-12), without a library call, so that a loop over
/// it vectorises: x = k·ln 2 + r with |r| ≤ ln 2 / 2, e^(−x) = 2^(−k) · e^(−r), the second factor
/// a degree-11 Taylor polynomial. Beyond x = 700 the result is e^(−700) (the weights it gives
/// are negligible either way).
// rustfmt takes minutes over the ten-deep Horner nesting below (exponential in the depth), and
// has nothing to change in it.
#[rustfmt::skip]
#[inline(always)]
pub fn exp_neg(x: f64) -> f64 {
    const LN2: f64 = std::f64::consts::LN_2;
    // Round-to-nearest by the 1.5·2^52 trick: exact for 0 ≤ t < 2^51, no libm call.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let x = x.clamp(0.0, 700.0);
    let shifted = x * (1.0 / LN2) + MAGIC;
    let kf = shifted - MAGIC;
    let k = shifted.to_bits() & 0x7ff;
    let t = -(x - kf * LN2);
    let p = 1.0
        + t * (1.0
            + t * (1.0 / 2.0
                + t * (1.0 / 6.0
                    + t * (1.0 / 24.0
                        + t * (1.0 / 120.0
                            + t * (1.0 / 720.0
                                + t * (1.0 / 5040.0
                                    + t * (1.0 / 40_320.0
                                        + t * (1.0 / 362_880.0
                                            + t * (1.0 / 3_628_800.0 + t / 39_916_800.0))))))))));
    p * f64::from_bits((1023 - k) << 52)
}

/// ⌊v⌋ as an integer, as `v.floor() as i64` gives it (saturating, NaN → 0), without the libm
/// call that `floor` is on the x86-64 baseline (no SSE4.1): the grids call it per point.
#[inline]
pub fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t.saturating_sub(i64::from((t as f64) > v))
}

/// How many of `items` satisfy `inside`, counted 64 at a time (which keeps the count
/// vectorised), or any figure below `need` as soon as even every item left could not bring the
/// count to `need`: a RANSAC hypothesis that cannot beat the best one's inlier count stops
/// there. A count of `need` or more is exact.
pub fn count_reaching<T>(items: &[T], need: usize, inside: impl Fn(&T) -> bool) -> usize {
    let mut k = 0;
    for (m, chunk) in items.chunks(64).enumerate() {
        if k + (items.len() - 64 * m) < need {
            break;
        }
        k += chunk.iter().filter(|x| inside(x)).count();
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn exp_neg_is_accurate() {
        for i in 0..=700_000 {
            let x = i as f64 / 1000.0;
            let (a, b) = (exp_neg(x), (-x).exp());
            assert!(((a - b) / b).abs() < 1e-12, "{x}: {a} vs {b}");
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert!((exp_neg(1e6) - (-700.0f64).exp()).abs() < 1e-310);
    }

    proptest! {
        #[test]
        fn floor_i64_is_floor(v in proptest::num::f64::ANY) {
            prop_assert_eq!(floor_i64(v), v.floor() as i64);
        }
    }

    #[test]
    fn floor_i64_edges() {
        for v in [
            0.0,
            -0.0,
            2.0,
            -2.0,
            2.5,
            -2.5,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -1e-300,
            9.3e18,
            -9.3e18,
        ] {
            assert_eq!(floor_i64(v), v.floor() as i64, "{v}");
        }
    }

    proptest! {
        /// A count that reaches `need` is the true count, and a shortened one stays below
        /// `need` (so a hypothesis is dropped only when it cannot beat the best).
        #[test]
        fn count_reaching_is_exact_where_it_reaches(
            items in proptest::collection::vec(any::<bool>(), 0..400),
            need in 0usize..450,
        ) {
            let all = items.iter().filter(|&&b| b).count();
            let got = count_reaching(&items, need, |&b| b);
            prop_assert!(got <= all);
            if all >= need {
                prop_assert_eq!(got, all);
            } else {
                prop_assert!(got < need);
            }
        }

        #[test]
        fn eigen_reconstructs_random_symmetric(a in -2.0f64..2.0, b in -2.0f64..2.0, c in -2.0f64..2.0,
                                               d in -2.0f64..2.0, e in -2.0f64..2.0, f in -2.0f64..2.0) {
            let m = Matrix3::new(a, d, e, d, b, f, e, f, c);
            let s = sym3_eigen(&m);
            prop_assert!(s.values[0] <= s.values[1] && s.values[1] <= s.values[2]);
            let r = s.vectors * Matrix3::from_diagonal(&Vector3::from(s.values)) * s.vectors.transpose();
            prop_assert!((r - m).norm() < 1e-7 * (1.0 + m.norm()), "residual {}", (r - m).norm());
            prop_assert!((s.vectors.transpose() * s.vectors - Matrix3::identity()).norm() < 1e-7);
        }
    }

    #[test]
    fn tiny_smallest_eigenvalue_is_accurate() {
        // A plane-like covariance: the normal's variance is 1e-8 of the others.
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1);
        let m = r * Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-12, 2e-4)) * r.transpose();
        let s = sym3_eigen(&m);
        assert!((s.values[0] - 1e-12).abs() < 1e-15, "{:?}", s.values);
        let axis = r * Vector3::y();
        assert!(s.vectors.column(0).dot(&axis).abs() > 0.999999);
    }
}
