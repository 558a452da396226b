//! RANSAC plane detection (PCL's `SACSegmentation` with `SACMODEL_PLANE`, `SAC_RANSAC` and
//! `setOptimizeCoefficients(true)`), deterministic by seed.
//!
//! PCL scores every hypothesis on every point. Here each hypothesis is scored on a fixed random
//! subset of at most `score_sample` points (the inlier ratio of 10 000 points is known to ±1 %),
//! the best one's inliers are then taken over all points and the plane is refit to them by least
//! squares, and its inliers taken again. The iteration count adapts as PCL's does: it stops once
//! the chance of never having drawn three inliers falls below 1 − `probability`.

use nalgebra::{Point3, Vector3};
use primgrasp_cloud::geom::Plane;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// RANSAC parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacParams {
    /// Inlier distance, metres (PCL: `setDistanceThreshold`, tutorial 0.01).
    pub distance: f64,
    /// Iteration cap (PCL: `setMaxIterations`, 1000).
    pub max_iterations: usize,
    /// Stop when this sure of having drawn an all-inlier sample (PCL: 0.99).
    pub probability: f64,
    /// Hypotheses are scored on at most this many points.
    pub score_sample: usize,
    /// Seed of the random sampler.
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        Self {
            distance: 0.01,
            max_iterations: 1000,
            probability: 0.99,
            score_sample: 10_000,
            seed: 12345,
        }
    }
}

/// A plane found by RANSAC.
#[derive(Debug, Clone)]
pub struct PlaneFit {
    /// The refit plane.
    pub plane: Plane,
    /// Indices (into the candidate slice) of its inliers.
    pub inliers: Vec<u32>,
    /// RANSAC iterations run.
    pub iterations: usize,
}

/// Finds the plane with the most inliers among `points[candidates]` whose normal passes `accept`.
/// The points are a cloud's own `f32` coordinates, read in place (each is widened to `f64`
/// where it is used, exactly) rather than copied.
pub fn ransac_plane(
    points: &[[f32; 3]],
    candidates: &[u32],
    params: &RansacParams,
    accept: impl Fn(&Vector3<f64>) -> bool,
) -> Option<PlaneFit> {
    let n = candidates.len();
    if n < 3 {
        return None;
    }
    let mut rng = Pcg64::seed_from_u64(params.seed);
    let sample: Vec<u32> = if n <= params.score_sample {
        candidates.to_vec()
    } else {
        (0..params.score_sample)
            .map(|_| candidates[rng.random_range(0..n)])
            .collect()
    };
    let mut best: Option<(usize, Plane)> = None;
    let mut needed = params.max_iterations as f64;
    let mut it = 0;
    let mut draws = 0;
    while (it as f64) < needed && it < params.max_iterations && draws < params.max_iterations * 10 {
        draws += 1;
        let a = at(points, candidates[rng.random_range(0..n)]);
        let b = at(points, candidates[rng.random_range(0..n)]);
        let c = at(points, candidates[rng.random_range(0..n)]);
        let Some(pl) = Plane::from_points(&a, &b, &c) else {
            continue;
        };
        it += 1;
        if !accept(&pl.normal) && !accept(&-pl.normal) {
            continue;
        }
        // Counted until even every point left could not beat the best count.
        let need = best.as_ref().map_or(0, |b| b.0 + 1);
        let score = primgrasp_cloud::geom::count_reaching(&sample, need, |&i| {
            pl.signed_distance(&at(points, i)).abs() <= params.distance
        });
        if best.as_ref().is_none_or(|(s, _)| score > *s) {
            best = Some((score, pl));
            let w = score as f64 / sample.len() as f64;
            let p_no_outlier = (1.0 - w.powi(3)).clamp(f64::EPSILON, 1.0 - f64::EPSILON);
            needed = (1.0 - params.probability).ln() / p_no_outlier.ln();
        }
    }
    let (_, mut plane) = best?;
    let inliers_of = |pl: &Plane| -> Vec<u32> {
        candidates
            .iter()
            .copied()
            .filter(|&i| pl.signed_distance(&at(points, i)).abs() <= params.distance)
            .collect()
    };
    // The refit runs on the hypothesis's inliers straight from one pass over the candidates
    // (the same points in the same order as collecting them first): their list is only needed
    // when the refit is rejected.
    let hypothesis = plane;
    let first_inliers = candidates
        .iter()
        .copied()
        .filter(|&i| hypothesis.signed_distance(&at(points, i)).abs() <= params.distance);
    let mut count = 0;
    let mut inliers = None;
    let refit = Plane::fit(first_inliers.inspect(|_| count += 1).map(|i| at(points, i)));
    if let Some((refit, _)) = refit {
        if accept(&refit.normal) || accept(&-refit.normal) {
            let again = inliers_of(&refit);
            if again.len() >= count / 2 {
                plane = refit;
                inliers = Some(again);
            }
        }
    }
    let inliers = inliers.unwrap_or_else(|| inliers_of(&hypothesis));
    Some(PlaneFit {
        plane,
        inliers,
        iterations: it,
    })
}

/// Point `i` of `points`, widened to `f64`.
#[inline]
fn at(points: &[[f32; 3]], i: u32) -> Point3<f64> {
    primgrasp_cloud::frames::p64(&points[i as usize])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    fn f32s(p: &Point3<f64>) -> [f32; 3] {
        [p.x as f32, p.y as f32, p.z as f32]
    }

    #[test]
    fn finds_a_noisy_plane_among_outliers() {
        let mut rng = Pcg64::seed_from_u64(1);
        let noise = Normal::new(0.0, 0.002).unwrap();
        let n_true = Vector3::new(0.1, -0.2, 1.0).normalize();
        let d_true = -0.3;
        let basis_u = primgrasp_cloud::geom::any_perpendicular(&n_true);
        let basis_v = n_true.cross(&basis_u);
        let mut pts = Vec::new();
        for _ in 0..20_000 {
            let (u, v): (f64, f64) = (rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
            let p = basis_u * u + basis_v * v - n_true * d_true + n_true * noise.sample(&mut rng);
            pts.push(f32s(&Point3::from(p)));
        }
        for _ in 0..10_000 {
            pts.push(f32s(&Point3::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(0.0..1.0),
            )));
        }
        let cand: Vec<u32> = (0..pts.len() as u32).collect();
        let fit = ransac_plane(&pts, &cand, &RansacParams::default(), |_| true).unwrap();
        let (n, d) = if fit.plane.normal.dot(&n_true) > 0.0 {
            (fit.plane.normal, fit.plane.d)
        } else {
            (-fit.plane.normal, -fit.plane.d)
        };
        assert!(
            n.angle(&n_true).to_degrees() < 0.5,
            "{}",
            n.angle(&n_true).to_degrees()
        );
        assert!((d - d_true).abs() < 0.001);
        assert!(
            fit.inliers.len() >= 20_000 && fit.inliers.len() < 21_000,
            "{}",
            fit.inliers.len()
        );
        // Same seed, same answer.
        let again = ransac_plane(&pts, &cand, &RansacParams::default(), |_| true).unwrap();
        assert_eq!(again.inliers, fit.inliers);
    }
}
