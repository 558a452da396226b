//! Inverse kinematics: Levenberg–Marquardt on the [`Arm`]'s geometric Jacobian, inside the
//! joint bounds (continuous joints wrap), with random restarts inside a time budget and a final
//! verification of every answer.
//!
//! Convergence is TRAC-IK's test: the twist from the reached pose to the target, expressed in
//! the target frame, is within `tol` componentwise (m for the linear part, rad for the angular).

use crate::kin::Arm;
use nalgebra::{Isometry3, Matrix6xX, Vector6};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::time::{Duration, Instant};

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Componentwise tolerance on the target-frame twist (TRAC-IK: 1e-5).
    pub tol: f64,
    /// Wall-clock budget per solve.
    pub budget: Duration,
    /// Iterations of one descent before it restarts from a random configuration.
    pub iterations_per_attempt: usize,
    /// Most restarts (a deterministic bound besides the time budget).
    pub max_attempts: usize,
    /// Seed of the restart generator.
    pub seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            tol: 1e-5,
            budget: Duration::from_millis(5),
            iterations_per_attempt: 40,
            max_attempts: 10_000,
            seed: 0,
        }
    }
}

/// Why a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IkStatus {
    /// Converged and verified.
    Solved,
    /// The time budget ran out.
    Timeout,
    /// `max_attempts` restarts were used up.
    Exhausted,
}

/// A reusable IK solver for one arm (holds its work buffers).
#[derive(Debug, Clone)]
pub struct IkSolver<'a> {
    arm: &'a Arm,
    /// Settings.
    pub options: IkOptions,
    jac: Matrix6xX<f64>,
    rng: Pcg64Mcg,
}

/// The 6-vector error (base frame: position, then rotation vector) from `cur` to `target`.
#[inline]
fn error(cur: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - cur.translation.vector;
    let dr = (target.rotation * cur.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// TRAC-IK's test: the error twist in the target frame, componentwise within `tol`.
#[inline]
pub fn within_tolerance(cur: &Isometry3<f64>, target: &Isometry3<f64>, tol: f64) -> bool {
    let inv = target.rotation.inverse();
    let dp = inv * (target.translation.vector - cur.translation.vector);
    let dr = (inv * cur.rotation).scaled_axis();
    dp.iter().chain(dr.iter()).all(|v| v.abs() <= tol)
}

impl<'a> IkSolver<'a> {
    /// A solver for `arm`.
    pub fn new(arm: &'a Arm, options: IkOptions) -> Self {
        IkSolver {
            arm,
            options,
            jac: Matrix6xX::zeros(arm.dof()),
            rng: Pcg64Mcg::seed_from_u64(options.seed),
        }
    }

    /// Restarts the random generator from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.options.seed = seed;
        self.rng = Pcg64Mcg::seed_from_u64(seed);
    }

    /// A configuration drawn uniformly within the bounds.
    pub fn random_config(&mut self) -> Vec<f64> {
        let arm = self.arm;
        (0..arm.dof())
            .map(|i| self.rng.random_range(arm.lower[i]..=arm.upper[i]))
            .collect()
    }

    /// Solves for `target` (tool in base frame) from `seed`. Returns the configuration (within
    /// the bounds, FK verified within `tol`) or why it stopped.
    pub fn solve(&mut self, target: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, IkStatus> {
        let t = *target;
        self.solve_projected(|_| t, seed)
    }

    /// Solves for a tool pose in a region: `project` maps a tool pose to the nearest pose of the
    /// region (a constant for a single target; a TSR's `nearest` for a TSR). The descent
    /// minimises the distance to the region and ends when the tool is within `tol` of its own
    /// projection, so the region's free directions are left free.
    pub fn solve_projected<F>(&mut self, project: F, seed: &[f64]) -> Result<Vec<f64>, IkStatus>
    where
        F: Fn(&Isometry3<f64>) -> Isometry3<f64>,
    {
        let start = Instant::now();
        let n = self.arm.dof();
        let mut q = seed.to_vec();
        q.resize(n, 0.0);
        self.arm.enforce_limits(&mut q);
        for attempt in 0..self.options.max_attempts {
            if attempt > 0 {
                q = self.random_config();
            }
            if self.descend(&project, &mut q, start) {
                let reached = self.arm.fk(&q);
                if within_tolerance(&reached, &project(&reached), self.options.tol)
                    && self.arm.within_limits(&q, 0.0)
                {
                    return Ok(q);
                }
            }
            if start.elapsed() >= self.options.budget {
                return Err(IkStatus::Timeout);
            }
        }
        Err(IkStatus::Exhausted)
    }

    /// Up to `count` solutions for `target` that differ pairwise by more than `min_gap` rad in
    /// some joint (wrapped for continuous joints), each from its own restart sequence, all
    /// inside the one time budget.
    pub fn solve_many(
        &mut self,
        target: &Isometry3<f64>,
        seed: &[f64],
        count: usize,
        min_gap: f64,
    ) -> Vec<Vec<f64>> {
        let start = Instant::now();
        let budget = self.options.budget;
        let mut out: Vec<Vec<f64>> = Vec::new();
        let mut from = seed.to_vec();
        while out.len() < count && start.elapsed() < budget {
            self.options.budget = budget.saturating_sub(start.elapsed());
            if let Ok(q) = self.solve(target, &from) {
                if out.iter().all(|o| self.gap(o, &q) > min_gap) {
                    out.push(q);
                }
            }
            from = self.random_config();
        }
        self.options.budget = budget;
        out
    }

    /// Largest joint difference between two configurations (continuous joints wrapped).
    pub fn gap(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .enumerate()
            .map(|(i, (x, y))| {
                let d = (x - y).abs();
                if self.arm.continuous[i] {
                    let t = d.rem_euclid(std::f64::consts::TAU);
                    t.min(std::f64::consts::TAU - t)
                } else {
                    d
                }
            })
            .fold(0.0, f64::max)
    }

    /// One damped descent from `q`; true when it reached the tolerance.
    fn descend<F>(&mut self, project: &F, q: &mut Vec<f64>, start: Instant) -> bool
    where
        F: Fn(&Isometry3<f64>) -> Isometry3<f64>,
    {
        let n = self.arm.dof();
        let tol = self.options.tol;
        let mut cur = self.arm.fk_jacobian(q, &mut self.jac);
        let mut target = project(&cur);
        let mut e = error(&cur, &target);
        let mut cost = e.norm_squared();
        let mut lambda = 1e-3;
        let mut trial = q.clone();
        for it in 0..self.options.iterations_per_attempt {
            if within_tolerance(&cur, &target, tol) {
                return true;
            }
            if it % 8 == 7 && start.elapsed() >= self.options.budget {
                return false;
            }
            // (JᵀJ + λ·(diag JᵀJ + 1e-6)) dq = Jᵀe, by Cholesky on the n × n system.
            let jtj = self.jac.transpose() * &self.jac;
            let jte = self.jac.transpose() * e;
            let mut improved = false;
            for _ in 0..6 {
                let mut a = jtj.clone();
                for d in 0..n {
                    a[(d, d)] += lambda * (jtj[(d, d)] + 1e-6);
                }
                let Some(ch) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let dq = ch.solve(&jte);
                for d in 0..n {
                    trial[d] = q[d] + dq[d];
                }
                self.arm.enforce_limits(&mut trial);
                let next = self.arm.fk(&trial);
                let near = project(&next);
                let e2 = error(&next, &near);
                let c2 = e2.norm_squared();
                if c2 < cost {
                    std::mem::swap(q, &mut trial);
                    cur = self.arm.fk_jacobian(q, &mut self.jac);
                    e = e2;
                    target = near;
                    cost = c2;
                    lambda = (lambda * 0.2).max(1e-9);
                    improved = true;
                    break;
                }
                lambda *= 8.0;
            }
            if !improved {
                return within_tolerance(&cur, &target, tol);
            }
        }
        within_tolerance(&cur, &target, tol)
    }
}
