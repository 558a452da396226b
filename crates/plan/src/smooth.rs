//! Trajectory smoothing by a Clarabel QP.
//!
//! A timed, collision-free reference (rest to rest, samples `dt` apart) becomes a trajectory of
//! knots every `knot_every` samples with constant acceleration between them, minimising the sum
//! of squared accelerations subject to: fixed endpoints at rest, joint position limits and a
//! trust region |x_k − p_k| ≤ δ around the reference at the knots, |v| ≤ vmax and |a| ≤ amax.
//! Because velocity is linear and acceleration constant between knots, the limits hold at every
//! resampled point, not only at the knots. The joints are independent, so the QP splits into
//! one small sparse problem per joint.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

/// Column-major triplets → CSC.
fn csc(m: usize, n: usize, mut t: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    t.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(t.len());
    let mut nzval = Vec::with_capacity(t.len());
    let mut last: Option<(usize, usize)> = None;
    for (r, c, v) in t {
        if last == Some((r, c)) {
            if let Some(x) = nzval.last_mut() {
                *x += v;
            }
            continue;
        }
        rowval.push(r);
        nzval.push(v);
        colptr[c + 1] += 1;
        last = Some((r, c));
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Smooths one joint: knots `h` apart carry position x_k and velocity v_k, and the
/// acceleration u_k is constant between knots (x_{k+1} = x_k + v_k h + u_k h²/2,
/// v_{k+1} = v_k + u_k h). Minimises Σ u_k² subject to rest at both ends on the reference's
/// endpoints, |x_k − p_k| ≤ δ and the position limits at the knots, |v_k| ≤ vmax and
/// |u_k| ≤ amax. With velocity linear and acceleration constant between knots, any sampling of
/// the result keeps within the limits. Returns (x, v, u) or `None` when Clarabel fails.
#[allow(clippy::too_many_arguments)]
fn smooth_joint(
    p: &[f64],
    h: f64,
    lo: f64,
    hi: f64,
    vmax: f64,
    amax: f64,
    delta: f64,
) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let k = p.len() - 1; // intervals
    let (ix, iv, iu) = (0, k + 1, 2 * (k + 1));
    let n = 3 * k + 2;
    // P = 2·I on the accelerations (½xᵀPx = Σ u²).
    let pm = csc(n, n, (0..k).map(|i| (iu + i, iu + i, 2.0)).collect());
    let q = vec![0.0; n];
    let mut at = Vec::new();
    let mut b = Vec::new();
    let mut row = 0;
    let eq = |at: &mut Vec<(usize, usize, f64)>,
              b: &mut Vec<f64>,
              row: &mut usize,
              terms: &[(usize, f64)],
              rhs: f64| {
        for &(c, v) in terms {
            at.push((*row, c, v));
        }
        b.push(rhs);
        *row += 1;
    };
    eq(&mut at, &mut b, &mut row, &[(ix, 1.0)], p[0]);
    eq(&mut at, &mut b, &mut row, &[(iv, 1.0)], 0.0);
    eq(&mut at, &mut b, &mut row, &[(ix + k, 1.0)], p[k]);
    eq(&mut at, &mut b, &mut row, &[(iv + k, 1.0)], 0.0);
    for i in 0..k {
        eq(
            &mut at,
            &mut b,
            &mut row,
            &[
                (ix + i + 1, 1.0),
                (ix + i, -1.0),
                (iv + i, -h),
                (iu + i, -h * h / 2.0),
            ],
            0.0,
        );
        eq(
            &mut at,
            &mut b,
            &mut row,
            &[(iv + i + 1, 1.0), (iv + i, -1.0), (iu + i, -h)],
            0.0,
        );
    }
    let n_eq = row;
    let le = |at: &mut Vec<(usize, usize, f64)>,
              b: &mut Vec<f64>,
              row: &mut usize,
              c: usize,
              s: f64,
              rhs: f64| {
        at.push((*row, c, s));
        b.push(rhs);
        *row += 1;
    };
    for i in 1..k {
        le(
            &mut at,
            &mut b,
            &mut row,
            ix + i,
            1.0,
            (p[i] + delta).min(hi),
        );
        le(
            &mut at,
            &mut b,
            &mut row,
            ix + i,
            -1.0,
            -(p[i] - delta).max(lo),
        );
    }
    for i in 0..=k {
        le(&mut at, &mut b, &mut row, iv + i, 1.0, vmax);
        le(&mut at, &mut b, &mut row, iv + i, -1.0, vmax);
    }
    for i in 0..k {
        le(&mut at, &mut b, &mut row, iu + i, 1.0, amax);
        le(&mut at, &mut b, &mut row, iu + i, -1.0, amax);
    }
    let am = csc(row, n, at);
    let cones = [ZeroConeT(n_eq), NonnegativeConeT(row - n_eq)];
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let x = &solver.solution.x;
            let u: Vec<f64> = (0..k).map(|i| x[iu + i].clamp(-amax, amax)).collect();
            // Integrate the (clamped) accelerations from rest so the knots are exactly
            // consistent; the end lands within solver tolerance of p[k] and is pinned there.
            let mut xs = vec![p[0]];
            let mut vs = vec![0.0];
            for (i, ui) in u.iter().enumerate() {
                xs.push(xs[i] + vs[i] * h + ui * h * h / 2.0);
                vs.push(vs[i] + ui * h);
            }
            Some((xs, vs, u))
        }
        _ => None,
    }
}

/// Smooths timed samples (`dt` apart, at rest at both ends) joint by joint with knots every
/// `knot_every` samples, and resamples the result every `dt`. `None` when a joint's QP fails or
/// the result strays from the reference's end by more than 1e-6 rad.
#[allow(clippy::too_many_arguments)]
pub fn smooth(
    samples: &[Vec<f64>],
    dt: f64,
    knot_every: usize,
    lower: &[f64],
    upper: &[f64],
    vmax: &[f64],
    amax: &[f64],
    delta: f64,
) -> Option<Vec<Vec<f64>>> {
    let n = lower.len();
    let m = knot_every.max(1);
    let last = samples.len().checked_sub(1)?;
    if last < 2 * m {
        return Some(samples.to_vec());
    }
    let k = last.div_ceil(m);
    let h = m as f64 * dt;
    let total = k * m;
    let mut out = vec![vec![0.0; n]; total + 1];
    for j in 0..n {
        let p: Vec<f64> = (0..=k).map(|i| samples[(i * m).min(last)][j]).collect();
        let (xs, vs, u) = smooth_joint(&p, h, lower[j], upper[j], vmax[j], amax[j], delta)?;
        if (xs[k] - p[k]).abs() > 1e-6 {
            return None;
        }
        for (s, row) in out.iter_mut().enumerate() {
            let i = (s / m).min(k - 1);
            let tau = (s - i * m) as f64 * dt;
            row[j] = xs[i] + vs[i] * tau + u[i] * tau * tau / 2.0;
        }
        out[total][j] = p[k];
    }
    Some(out)
}

/// Σ of squared finite-difference accelerations (the QP's objective).
pub fn roughness(samples: &[Vec<f64>], dt: f64) -> f64 {
    samples
        .windows(3)
        .map(|w| {
            w[0].iter()
                .zip(&w[1])
                .zip(&w[2])
                .map(|((a, b), c)| ((c - 2.0 * b + a) / (dt * dt)).powi(2))
                .sum::<f64>()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traj::{time_path, within_limits};

    #[test]
    fn smoothing_lowers_acceleration_within_limits_and_trust_region() {
        let path = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![1.0, 1.0]];
        let (v, a) = ([0.6, 0.6], [1.0, 1.0]);
        let dt = 0.01;
        let p = time_path(&path, dt, &v, &a).expect("timed");
        let x = smooth(&p, dt, 10, &[-3.0, -3.0], &[3.0, 3.0], &v, &a, 0.05).expect("solved");
        assert!(within_limits(&x, dt, &v, &a, 1e-6));
        assert!(roughness(&x, dt) < roughness(&p, dt));
        // At the knots, within the trust region of the reference.
        for (xi, pi) in x.iter().zip(&p).step_by(10) {
            assert!(xi.iter().zip(pi).all(|(u, w)| (u - w).abs() <= 0.05 + 1e-9));
        }
        assert_eq!(x[0], p[0]);
        assert_eq!(x.last(), p.last());
    }
}
