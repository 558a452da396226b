//! Surface variation σ (paper eq. 1–4) and the metric Δ (eq. 5), with Table I.
//!
//! For each point p*, its neighbourhood (a radius in metres, or the N nearest points) gives a
//! covariance C = (1/N) Σ ξᵢ (pᵢ − p̄)(pᵢ − p̄)ᵀ (eq. 2) and σ = λ0 / (λ0 + λ1 + λ2) (eq. 4), from
//! the closed-form symmetric 3×3 eigensolver.
//!
//! **Weights ξᵢ.** The paper takes them "as in \[24\]" (Rusu et al., RAS 2008), where
//! ξᵢ = exp(−dᵢ²/μ²), dᵢ the distance from pᵢ to p* and μ the mean of those distances. Our reading
//! applies that Gaussian to every neighbour (\[24\] reserves it for suspected outliers, which radius
//! outlier removal has already dropped here). [`Weighting::Uniform`] gives ξᵢ = 1: exactly PCL's
//! `curvature` from `NormalEstimation`.
//!
//! **Δ.** Points in the upper quartile of σ are left out (footnote 4: edges), then
//! Δ = M*/M is the fraction of the rest with σ ≤ δ = 0.01.

use nalgebra::{Matrix3, Point3, Vector3};
use primgrasp_cloud::geom::{exp_neg, sym3_eigen, Moments};
use primgrasp_cloud::grid::{CellGrid, Offsets};
use primgrasp_cloud::kdtree::KdTree;
use primgrasp_cloud::lanes::{lane_sum, lanes, LANES};

/// The neighbourhood of each point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Neighbourhood {
    /// All points within this radius, m.
    Radius(f64),
    /// The N nearest points (the point itself included), as PCL's `setKSearch`.
    Knn(usize),
}

/// Covariance weights ξᵢ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weighting {
    /// ξᵢ = exp(−dᵢ²/μ²) (the paper's \[24\]).
    Gaussian,
    /// ξᵢ = 1: PCL's `curvature`.
    Uniform,
}

/// Parameters of σ and Δ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VariationParams {
    /// The neighbourhood.
    pub neighbourhood: Neighbourhood,
    /// The weights.
    pub weighting: Weighting,
    /// δ of eq. 5 (paper: 0.01).
    pub delta_threshold: f64,
    /// Leave out the upper quartile of σ before Δ (footnote 4).
    pub trim_upper_quartile: bool,
}

/// Table I thresholds: sphere if Δ ≤ `sphere_max`, cylinder if Δ ≤ `cylinder_max`, else box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableOne {
    /// Paper: 0.10.
    pub sphere_max: f64,
    /// Paper: 0.40.
    pub cylinder_max: f64,
}

impl Default for TableOne {
    fn default() -> Self {
        Self {
            sphere_max: 0.10,
            cylinder_max: 0.40,
        }
    }
}

/// The three primitive classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PrimitiveKind {
    /// Spherical.
    Sphere,
    /// Cylindrical.
    Cylinder,
    /// Box-like.
    Box,
}

impl PrimitiveKind {
    /// Lower-case name, as in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sphere => "sphere",
            Self::Cylinder => "cylinder",
            Self::Box => "box",
        }
    }
}

impl TableOne {
    /// The paper's Table I.
    pub fn classify(&self, delta: f64) -> PrimitiveKind {
        if delta <= self.sphere_max {
            PrimitiveKind::Sphere
        } else if delta <= self.cylinder_max {
            PrimitiveKind::Cylinder
        } else {
            PrimitiveKind::Box
        }
    }
}

/// σ for every point; NaN where the neighbourhood has fewer than 3 points or no spread.
pub fn surface_variation(points: &[Point3<f64>], params: &VariationParams) -> Vec<f64> {
    let all: Vec<usize> = (0..points.len()).collect();
    surface_variation_at(points, &all, params)
}

/// σ at the points `queries` (indices into `points`), their neighbourhoods taken from all of
/// `points`.
pub fn surface_variation_at(
    points: &[Point3<f64>],
    queries: &[usize],
    params: &VariationParams,
) -> Vec<f64> {
    let mut off = Offsets::default();
    match params.neighbourhood {
        Neighbourhood::Radius(r) => {
            let g = CellGrid::new(points, r);
            queries
                .iter()
                .map(|&q| {
                    g.offsets_within(&points[q], &mut off);
                    sigma_of(&off, params.weighting)
                })
                .collect()
        }
        Neighbourhood::Knn(k) => {
            let t = KdTree::new(points);
            let mut knn: Vec<(usize, f64)> = Vec::new();
            queries
                .iter()
                .map(|&q| {
                    let p = &points[q];
                    t.nearest_n(p, k, &mut knn);
                    off.clear();
                    for &(j, _) in &knn {
                        let d = points[j] - p;
                        off.push(&d, d.norm_squared());
                    }
                    sigma_of(&off, params.weighting)
                })
                .collect()
        }
    }
}

/// σ of one neighbourhood (offsets from p*): the weighted covariance of eq. 2 about the
/// weighted mean, then λ0 / (λ0 + λ1 + λ2). NaN with fewer than 3 points or no spread.
fn sigma_of(off: &Offsets, weighting: Weighting) -> f64 {
    let k = off.len();
    if k < 3 {
        return f64::NAN;
    }
    // Gaussian: ξᵢ = exp(−dᵢ²/μ²), μ the mean distance.
    let inv_mu2 = match weighting {
        Weighting::Uniform => None,
        Weighting::Gaussian => {
            let mut acc = [0.0f64; LANES];
            let (groups, rest) = lanes(off.d2());
            for g in groups {
                for l in 0..LANES {
                    acc[l] += g[l].sqrt();
                }
            }
            for (l, v) in rest.iter().enumerate() {
                acc[l] += v.sqrt();
            }
            let mu = lane_sum(&acc) / k as f64;
            if mu <= 0.0 {
                return f64::NAN;
            }
            Some(1.0 / (mu * mu))
        }
    };
    // Σξ, Σξd and the upper triangle of Σξddᵀ, in lanes.
    let mut acc = [[0.0f64; LANES]; 10];
    let add = |acc: &mut [[f64; LANES]; 10], l: usize, x: f64, y: f64, z: f64, d2: f64| {
        let w = inv_mu2.map_or(1.0, |s| exp_neg(d2 * s));
        acc[0][l] += w;
        acc[1][l] += x * w;
        acc[2][l] += y * w;
        acc[3][l] += z * w;
        acc[4][l] += x * x * w;
        acc[5][l] += x * y * w;
        acc[6][l] += x * z * w;
        acc[7][l] += y * y * w;
        acc[8][l] += y * z * w;
        acc[9][l] += z * z * w;
    };
    let (xs, xr) = lanes(off.x());
    let (ys, yr) = lanes(&off.y()[..k]);
    let (zs, zr) = lanes(&off.z()[..k]);
    let (ds, dr) = lanes(&off.d2()[..k]);
    for (((x, y), z), d) in xs.zip(ys).zip(zs).zip(ds) {
        for l in 0..LANES {
            add(&mut acc, l, x[l], y[l], z[l], d[l]);
        }
    }
    for (l, (((x, y), z), d)) in xr.iter().zip(yr).zip(zr).zip(dr).enumerate() {
        add(&mut acc, l, *x, *y, *z, *d);
    }
    let s = acc.map(|a| lane_sum(&a));
    let n = s[0];
    let m = Vector3::new(s[1], s[2], s[3]) / n;
    let cov =
        Matrix3::new(s[4], s[5], s[6], s[5], s[7], s[8], s[6], s[8], s[9]) / n - m * m.transpose();
    let l = sym3_eigen(&cov).values;
    let t = l[0].max(0.0) + l[1].max(0.0) + l[2].max(0.0);
    if t > 0.0 {
        l[0].max(0.0) / t
    } else {
        f64::NAN
    }
}

/// Unit surface normals: the smallest principal axis of each point's radius neighbourhood
/// (unweighted, as PCL's `NormalEstimation`), turned toward `viewpoint`. Zero where the
/// neighbourhood has fewer than 3 points.
pub fn normals(
    points: &[Point3<f64>],
    radius: f64,
    viewpoint: &Point3<f64>,
) -> Vec<nalgebra::Vector3<f64>> {
    let g = CellGrid::new(points, radius);
    // Every point is a query: the symmetric neighbour lists compute each distance once.
    let (flat, start) = g.neighbour_lists();
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let nb = &flat[start[i]..start[i + 1]];
            if nb.len() < 3 {
                return nalgebra::Vector3::zeros();
            }
            let mut m = Moments::with_origin(*p);
            for &j in nb {
                m.add(&points[j as usize], 1.0);
            }
            toward(
                &sym3_eigen(&m.covariance()).vectors.column(0).into_owned(),
                p,
                viewpoint,
            )
        })
        .collect()
}

/// The unoriented normal `n` at `p`, turned toward `viewpoint`.
pub fn toward(
    n: &nalgebra::Vector3<f64>,
    p: &Point3<f64>,
    viewpoint: &Point3<f64>,
) -> nalgebra::Vector3<f64> {
    if n.dot(&(viewpoint - p)) < 0.0 {
        -n
    } else {
        *n
    }
}

/// Δ of eq. 5 from the σ of an object's points; `None` if no σ is finite.
pub fn delta(sigma: &[f64], params: &VariationParams) -> Option<f64> {
    let mut s: Vec<f64> = sigma.iter().copied().filter(|v| v.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let kept = if params.trim_upper_quartile {
        (3 * s.len() / 4).max(1)
    } else {
        s.len()
    };
    let flat = s[..kept]
        .iter()
        .filter(|&&v| v <= params.delta_threshold)
        .count();
    Some(flat as f64 / kept as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, Normal};

    fn params(r: f64, w: Weighting) -> VariationParams {
        VariationParams {
            neighbourhood: Neighbourhood::Radius(r),
            weighting: w,
            delta_threshold: 0.01,
            trim_upper_quartile: true,
        }
    }

    #[test]
    fn noisy_plane_has_sigma_near_zero() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
        let n = Normal::new(0.0, 0.0005).unwrap();
        let pts: Vec<Point3<f64>> = (0..3000)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    n.sample(&mut rng),
                )
            })
            .collect();
        for w in [Weighting::Uniform, Weighting::Gaussian] {
            let s = surface_variation(&pts, &params(0.02, w));
            let mean = s.iter().filter(|v| v.is_finite()).sum::<f64>() / s.len() as f64;
            assert!(mean < 0.003, "{w:?}: mean σ {mean}");
        }
    }

    #[test]
    fn sphere_patch_matches_the_analytic_value() {
        // A dense sphere of radius R: for a radius-ρ neighbourhood, λ0/Σλ → ρ²/(24 R²) for small
        // ρ/R (uniform weights): the cap's height r²/2R has variance ρ⁴/48R² over a disc whose
        // in-plane variance is ρ²/2.
        let r_s = 0.05;
        let mut pts = Vec::new();
        let n = 60_000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        for i in 0..n {
            let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rad = (1.0 - y * y).sqrt();
            let th = golden * i as f64;
            pts.push(Point3::new(
                r_s * rad * th.cos(),
                r_s * y,
                r_s * rad * th.sin(),
            ));
        }
        let rho = 0.012;
        let p = params(rho, Weighting::Uniform);
        let full = surface_variation(&pts, &p);
        let mean = full.iter().sum::<f64>() / full.len() as f64;
        let want = rho * rho / (24.0 * r_s * r_s);
        assert!(
            (mean - want).abs() / want < 0.1,
            "σ {mean} vs analytic {want}"
        );
    }

    #[test]
    fn delta_trims_the_upper_quartile() {
        let s = vec![0.0, 0.0, 0.02, 0.5];
        let p = params(0.01, Weighting::Uniform);
        assert_eq!(delta(&s, &p), Some(2.0 / 3.0));
        assert_eq!(TableOne::default().classify(0.05), PrimitiveKind::Sphere);
        assert_eq!(TableOne::default().classify(0.3), PrimitiveKind::Cylinder);
        assert_eq!(TableOne::default().classify(0.41), PrimitiveKind::Box);
    }
}
