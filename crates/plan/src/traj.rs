//! Joint paths and their timing: densifying, arclength parametrisation, and a rest-to-rest
//! quintic time scaling sampled at a fixed rate that keeps every joint within its velocity and
//! acceleration limits (checked on the samples' finite differences).

/// Joint-space distance between two configurations (Euclidean, rad).
pub fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Linear interpolation.
pub fn lerp(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect()
}

/// The path with extra points so that no two consecutive points differ by more than `step`
/// in any joint.
pub fn densify(path: &[Vec<f64>], step: f64) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for w in path.windows(2) {
        let d = w[0]
            .iter()
            .zip(&w[1])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let n = ((d / step).ceil() as usize).max(1);
        for k in 0..n {
            out.push(lerp(&w[0], &w[1], k as f64 / n as f64));
        }
    }
    if let Some(l) = path.last() {
        out.push(l.clone());
    }
    out
}

/// The point at normalised arclength `u` ∈ [0, 1] of a piecewise-linear path with cumulative
/// lengths `cum` (cum[0] = 0).
fn at(path: &[Vec<f64>], cum: &[f64], u: f64) -> Vec<f64> {
    let total = *cum.last().unwrap_or(&0.0);
    if total <= 0.0 || path.len() < 2 {
        return path.first().cloned().unwrap_or_default();
    }
    let s = u.clamp(0.0, 1.0) * total;
    let k = cum.partition_point(|&c| c < s).clamp(1, path.len() - 1);
    let seg = cum[k] - cum[k - 1];
    let t = if seg > 0.0 {
        (s - cum[k - 1]) / seg
    } else {
        0.0
    };
    lerp(&path[k - 1], &path[k], t)
}

/// Quintic smoothstep: zero velocity and acceleration at both ends.
fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// Whether samples `dt` apart respect `vmax` and `amax` (finite differences, `slack` relative).
pub fn within_limits(
    samples: &[Vec<f64>],
    dt: f64,
    vmax: &[f64],
    amax: &[f64],
    slack: f64,
) -> bool {
    let n = vmax.len();
    for w in samples.windows(2) {
        for j in 0..n {
            if (w[1][j] - w[0][j]).abs() / dt > vmax[j] * (1.0 + slack) {
                return false;
            }
        }
    }
    for w in samples.windows(3) {
        for j in 0..n {
            if (w[2][j] - 2.0 * w[1][j] + w[0][j]).abs() / (dt * dt) > amax[j] * (1.0 + slack) {
                return false;
            }
        }
    }
    true
}

/// Times a joint path rest to rest: a quintic time scaling of its arclength, sampled every `dt`,
/// with the duration grown until every joint's finite-difference velocity and acceleration are
/// within `vmax` and `amax`. Returns the samples (first = path start, last = path end), or
/// `None` when no duration up to 10 minutes meets the limits (a jump in the path).
pub fn time_path(path: &[Vec<f64>], dt: f64, vmax: &[f64], amax: &[f64]) -> Option<Vec<Vec<f64>>> {
    if path.len() < 2 {
        return Some(path.to_vec());
    }
    let mut cum = vec![0.0];
    for w in path.windows(2) {
        cum.push(cum.last().unwrap_or(&0.0) + dist(&w[0], &w[1]));
    }
    let total = *cum.last().unwrap_or(&0.0);
    if total <= 1e-12 {
        return Some(vec![path[0].clone(), path[path.len() - 1].clone()]);
    }
    // A first guess from the straight-line figures of the quintic (peak speed 1.875·L/T, peak
    // acceleration 5.77·L/T²) on the joint that moves most relative to its limits.
    let n = vmax.len();
    let mut travel = vec![0.0; n];
    for w in path.windows(2) {
        for j in 0..n {
            travel[j] += (w[1][j] - w[0][j]).abs();
        }
    }
    let mut t = (0..n)
        .map(|j| (1.875 * travel[j] / vmax[j]).max((5.7735 * travel[j] / amax[j]).sqrt()))
        .fold(dt * 2.0, f64::max);
    loop {
        let steps = (t / dt).ceil().max(2.0) as usize;
        let samples: Vec<Vec<f64>> = (0..=steps)
            .map(|k| at(path, &cum, smoothstep(k as f64 / steps as f64)))
            .collect();
        if within_limits(&samples, dt, vmax, amax, 0.0) {
            return Some(samples);
        }
        if t > 600.0 {
            return None;
        }
        t *= 1.15;
    }
}

/// Times a path of straight segments (a planner's waypoints) rest to rest at every waypoint:
/// each segment gets its own quintic time scaling, so no corner is taken at speed. The QP
/// smoother then removes the stops within its trust region.
pub fn time_segments(
    waypoints: &[Vec<f64>],
    dt: f64,
    vmax: &[f64],
    amax: &[f64],
) -> Option<Vec<Vec<f64>>> {
    let mut out: Vec<Vec<f64>> = Vec::new();
    for w in waypoints.windows(2) {
        let seg = time_path(&[w[0].clone(), w[1].clone()], dt, vmax, amax)?;
        let skip = usize::from(!out.is_empty());
        out.extend(seg.into_iter().skip(skip));
    }
    if out.is_empty() {
        out.extend(waypoints.first().cloned());
    }
    Some(out)
}

/// Finite-difference velocities and accelerations of samples `dt` apart (zero at the ends).
pub fn derivatives(samples: &[Vec<f64>], dt: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let m = samples.len();
    let n = samples.first().map_or(0, Vec::len);
    let mut v = vec![vec![0.0; n]; m];
    let mut a = vec![vec![0.0; n]; m];
    for i in 1..m.saturating_sub(1) {
        for j in 0..n {
            v[i][j] = (samples[i + 1][j] - samples[i - 1][j]) / (2.0 * dt);
            a[i][j] = (samples[i + 1][j] - 2.0 * samples[i][j] + samples[i - 1][j]) / (dt * dt);
        }
    }
    (v, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timed_segments_respect_limits_and_ends() {
        let path = vec![vec![0.0, 0.0], vec![1.0, 0.2], vec![1.2, -0.8]];
        let (v, a) = ([0.6, 0.8], [1.0, 1.5]);
        let s = time_segments(&path, 0.01, &v, &a).expect("timed");
        assert_eq!(s[0], path[0]);
        assert!(dist(s.last().unwrap(), &path[2]) < 1e-12);
        assert!(within_limits(&s, 0.01, &v, &a, 0.0));
        // Not slow: each segment within 1.3× of the quintic's bound on its limiting joint.
        let bound = |d: [f64; 2]| -> f64 {
            (0..2)
                .map(|j| (1.875 * d[j] / v[j]).max((5.7735 * d[j] / a[j]).sqrt()))
                .fold(0.0, f64::max)
        };
        let t = (s.len() - 1) as f64 * 0.01;
        let want = bound([1.0, 0.2]) + bound([0.2, 1.0]);
        assert!(t <= 1.3 * want + 0.05, "{t} s against {want} s");
    }

    #[test]
    fn timed_straight_path_is_near_the_quintic_bound() {
        let path = densify(&[vec![0.0, 0.0], vec![0.5, -1.0]], 0.01);
        let (v, a) = ([0.6, 0.8], [1.0, 1.5]);
        let s = time_path(&path, 0.01, &v, &a).expect("timed");
        assert!(within_limits(&s, 0.01, &v, &a, 0.0));
        let want = (1.875 * 1.0 / 0.8f64).max((5.7735 * 1.0 / 1.5f64).sqrt());
        let t = (s.len() - 1) as f64 * 0.01;
        assert!(t <= 1.2 * want + 0.05, "{t} s against {want} s");
    }

    #[test]
    fn a_jump_in_a_dense_path_is_refused_or_timed_within_limits() {
        // A continuous joint wrapping by 2π between two samples of a dense path.
        let mut path: Vec<Vec<f64>> = (0..50).map(|k| vec![3.0 + 0.002 * k as f64, 0.0]).collect();
        path.extend((0..50).map(|k| vec![-3.1 + 0.002 * k as f64, 0.0]));
        let (v, a) = ([0.6, 0.8], [1.0, 1.5]);
        if let Some(s) = time_path(&path, 0.01, &v, &a) {
            assert!(within_limits(&s, 0.01, &v, &a, 0.0));
        }
    }

    #[test]
    fn densify_bounds_the_step() {
        let p = densify(&[vec![0.0, 0.0], vec![0.1, -0.35]], 0.01);
        assert!(p.windows(2).all(|w| w[0]
            .iter()
            .zip(&w[1])
            .all(|(a, b)| (a - b).abs() <= 0.01 + 1e-12)));
        assert_eq!(p.len(), 36);
    }
}
