//! Shared-control intent (paper §V): which grasp is the operator heading for?
//!
//! Each candidate grasp i has a position p_i and orientation R_i, and a symmetry: a parallel
//! gripper turned 180° about its approach is the same grasp ([`Symmetry::Flip`]), and a top
//! grasp on a sphere or an upright cylinder (and any sphere grasp) is free in yaw about its
//! approach ([`Symmetry::FreeYaw`], as its TSR says). From an end-effector pose (p, R):
//!
//! - distance cost d_i = |p − p_i| / σ_d (σ_d in m);
//! - alignment cost a_i = θ_i / σ_a, with θ_i the smallest rotation angle from R to any
//!   equivalent of R_i (rad; for `FreeYaw`, the angle between the approach axes);
//! - cost c_i = d_i + a_i.
//!
//! Two scores, selectable ([`Mode`]):
//! - [`Mode::Paper`]: the paper's memoryless score, confidence_i ∝ exp(−c_i) normalised over
//!   the grasps (a weighted distance plus orientation term);
//! - [`Mode::Bayes`] (default): a recursive Bayesian filter over "the goal is grasp i". The
//!   likelihood of a pose is Boltzmann, exp(−β c_i), applied at rate dt/τ_obs so that the result
//!   does not depend on the pose rate; the prediction step lets the goal change with rate
//!   1/τ_switch, which pulls the belief toward uniform, and while the operator stops (tool speed
//!   below v_stop and ω_stop) only the prediction runs, so the belief decays toward uniform.
//!   The Bayesian cost adds a third cue, as that follow-up work does: the directedness of the
//!   tool's motion toward grasp i, u_i = (1 − cos ∠(ṗ, p_i − p)) / 2 ∈ [0, 1], weighted by
//!   w_dir, so that a grasp the operator passes on the way to another does not take over. The
//!   cue uses the velocity smoothed over τ_obs and fades out within σ_d of the grasp (and the
//!   turning cue within σ_a), where the direction to it is noise. Likewise for turning:
//!   (1 − cos ∠(ω, the rotation toward grasp i)) / 2.
//!   This is the direction of Jain & Argall, IROS 2018.
//!
//! An update costs O(#grasps) and allocates nothing.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// A grasp's symmetry about its approach axis (tool z).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Symmetry {
    /// Only the pose itself.
    None,
    /// The pose and the pose turned 180° about the approach (a parallel gripper).
    Flip,
    /// Any turn about the approach.
    FreeYaw,
}

/// Scoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Recursive Bayesian filter with a Boltzmann likelihood.
    Bayes,
    /// The paper's memoryless weighted score.
    Paper,
}

/// Parameters, each with its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntentParams {
    /// Scoring.
    pub mode: Mode,
    /// Distance scale σ_d, m.
    pub sigma_d: f64,
    /// Angle scale σ_a, rad.
    pub sigma_a: f64,
    /// Rationality β (unitless).
    pub beta: f64,
    /// Observation time constant τ_obs, s.
    pub tau_obs: f64,
    /// Goal-switch time constant τ_switch, s.
    pub tau_switch: f64,
    /// Below this tool speed (m/s) and `omega_stop` the operator counts as stopped.
    pub v_stop: f64,
    /// Rad/s.
    pub omega_stop: f64,
    /// Weight of the directedness cue in the Bayesian cost (unitless; 0 turns it off).
    pub w_dir: f64,
}

impl Default for IntentParams {
    fn default() -> Self {
        IntentParams {
            mode: Mode::Bayes,
            sigma_d: 0.20,
            sigma_a: 0.5,
            beta: 2.0,
            tau_obs: 0.1,
            tau_switch: 2.0,
            v_stop: 0.005,
            omega_stop: 0.02,
            w_dir: 8.0,
        }
    }
}

/// One candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Tool position, base frame.
    pub position: Vector3<f64>,
    /// Tool orientation, base frame.
    pub rotation: UnitQuaternion<f64>,
    /// Symmetry about the approach.
    pub symmetry: Symmetry,
}

/// Errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IntentError {
    /// No candidates.
    #[error("no candidate grasps: the intent tracker needs at least one")]
    Empty,
    /// A pose earlier than the previous one.
    #[error("time {t} s is before the previous pose's {prev} s: poses must come in time order")]
    TimeOrder {
        /// This pose's time.
        t: f64,
        /// The previous time.
        prev: f64,
    },
    /// A parameter out of its domain.
    #[error("{0}")]
    Param(String),
}

/// The smallest angle from `r` to an equivalent of the candidate's orientation.
#[inline]
pub fn alignment(r: &UnitQuaternion<f64>, c: &Candidate) -> f64 {
    match c.symmetry {
        Symmetry::FreeYaw => {
            let a = r * Vector3::z();
            let b = c.rotation * Vector3::z();
            a.dot(&b).clamp(-1.0, 1.0).acos()
        }
        sym => {
            // |q·e| = cos(θ/2) for unit quaternions q, e.
            let q = c.rotation.quaternion();
            let e = r.quaternion();
            let w0 = q.dot(e).abs();
            let w = if sym == Symmetry::Flip {
                // The flipped grasp: q times 180° about z (w = 0, k = 1).
                let f = q * nalgebra::Quaternion::new(0.0, 0.0, 0.0, 1.0);
                w0.max(f.dot(e).abs())
            } else {
                w0
            };
            2.0 * w.min(1.0).acos()
        }
    }
}

/// The direction (base frame) in which `r` must turn toward the candidate's nearest
/// equivalent, scaled by sin(θ/2) (θ the angle left): no logarithm, no trigonometry.
#[inline]
fn rotation_toward(r: &UnitQuaternion<f64>, c: &Candidate) -> Vector3<f64> {
    match c.symmetry {
        Symmetry::FreeYaw => {
            let a = r * Vector3::z();
            let b = c.rotation * Vector3::z();
            // |a × b| = sin θ; halve it to match sin(θ/2) for small θ.
            a.cross(&b) * 0.5
        }
        sym => {
            let mut q = *c.rotation.quaternion();
            let e = r.quaternion();
            if sym == Symmetry::Flip {
                let f = q * nalgebra::Quaternion::new(0.0, 0.0, 0.0, 1.0);
                if f.dot(e).abs() > q.dot(e).abs() {
                    q = f;
                }
            }
            let rel = q * e.conjugate();
            let v = rel.vector().into_owned();
            if rel.w < 0.0 {
                -v
            } else {
                v
            }
        }
    }
}

/// The orientation of the candidate nearest `r` (its flip when that is nearer).
pub fn nearest_equivalent(r: &UnitQuaternion<f64>, c: &Candidate) -> UnitQuaternion<f64> {
    match c.symmetry {
        Symmetry::None => c.rotation,
        Symmetry::Flip => {
            let f = c.rotation
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
            if f.angle_to(r) < c.rotation.angle_to(r) {
                f
            } else {
                c.rotation
            }
        }
        Symmetry::FreeYaw => {
            // Turn the candidate about its approach so its x axis is as close as possible to r's.
            let z = c.rotation * Vector3::z();
            let x = c.rotation * Vector3::x();
            let y = z.cross(&x);
            let rx = r * Vector3::x();
            let ang = rx.dot(&y).atan2(rx.dot(&x));
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(z), ang) * c.rotation
        }
    }
}

/// The streaming tracker.
#[derive(Debug, Clone)]
pub struct IntentTracker {
    /// The candidates.
    pub candidates: Vec<Candidate>,
    /// Parameters.
    pub params: IntentParams,
    belief: Vec<f64>,
    costs: Vec<f64>,
    last: Option<(f64, Isometry3<f64>)>,
    /// Smoothed tool velocity (m/s) and angular velocity (rad/s), time constant τ_obs.
    vel: (Vector3<f64>, Vector3<f64>),
}

impl IntentTracker {
    /// A tracker over `candidates`, starting uniform.
    pub fn new(candidates: Vec<Candidate>, params: IntentParams) -> Result<Self, IntentError> {
        if candidates.is_empty() {
            return Err(IntentError::Empty);
        }
        for (name, v) in [
            ("sigma_d (m)", params.sigma_d),
            ("sigma_a (rad)", params.sigma_a),
            ("beta", params.beta),
            ("tau_obs (s)", params.tau_obs),
            ("tau_switch (s)", params.tau_switch),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(IntentError::Param(format!(
                    "{name} = {v}: need a positive number"
                )));
            }
        }
        let n = candidates.len();
        Ok(IntentTracker {
            candidates,
            params,
            belief: vec![1.0 / n as f64; n],
            costs: vec![0.0; n],
            last: None,
            vel: (Vector3::zeros(), Vector3::zeros()),
        })
    }

    /// The cost c_i of each candidate at pose `ee` (into `out`).
    #[inline]
    fn cost(&self, ee: &Isometry3<f64>, c: &Candidate) -> f64 {
        let d = (ee.translation.vector - c.position).norm() / self.params.sigma_d;
        let a = alignment(&ee.rotation, c) / self.params.sigma_a;
        d + a
    }

    /// Takes the end-effector pose at time `t` (s).
    pub fn update(&mut self, t: f64, ee: &Isometry3<f64>) -> Result<(), IntentError> {
        let p = self.params;
        let (dt, moving, heading) = match self.last {
            Some((t0, _)) if t < t0 => return Err(IntentError::TimeOrder { t, prev: t0 }),
            Some((t0, e0)) => {
                let dt = t - t0;
                let step = ee.translation.vector - e0.translation.vector;
                let v = step.norm();
                let w = e0.rotation.angle_to(&ee.rotation);
                let moving = dt > 0.0 && (v / dt > p.v_stop || w / dt > p.omega_stop);
                if dt > 0.0 {
                    // Directedness uses the velocity smoothed over τ_obs, so that a brief
                    // correction does not read as heading elsewhere.
                    let a = 1.0 - (-dt / p.tau_obs).exp();
                    let turn = (ee.rotation * e0.rotation.inverse()).scaled_axis();
                    self.vel.0 += (step / dt - self.vel.0) * a;
                    self.vel.1 += (turn / dt - self.vel.1) * a;
                }
                let (lv, av) = (self.vel.0.norm(), self.vel.1.norm());
                let heading = (lv > p.v_stop).then(|| self.vel.0 / lv);
                let turning = (av > p.omega_stop).then(|| self.vel.1 / av);
                (dt, moving, (heading, turning))
            }
            None => (p.tau_obs, true, (None, None)),
        };
        let (heading, turning) = heading;
        self.last = Some((t, *ee));
        match p.mode {
            Mode::Paper => {
                let mut sum = 0.0;
                for i in 0..self.candidates.len() {
                    let v = (-self.cost(ee, &self.candidates[i])).exp();
                    self.belief[i] = v;
                    sum += v;
                }
                self.normalise(sum);
            }
            Mode::Bayes => {
                let n = self.candidates.len() as f64;
                let h = 1.0 - (-dt / p.tau_switch).exp();
                let k = p.beta * dt / p.tau_obs;
                let mut sum = 0.0;
                // Costs are shifted by their minimum so the exponentials cannot all underflow.
                let mut cmin = f64::INFINITY;
                if moving {
                    for i in 0..self.candidates.len() {
                        let mut c = self.cost(ee, &self.candidates[i]);
                        let cand = &self.candidates[i];
                        if let Some(hd) = heading {
                            let to = cand.position - ee.translation.vector;
                            let n = to.norm();
                            if n > 1e-9 {
                                // Faded out within σ_d of the grasp, where direction is noise.
                                let fade = (n / p.sigma_d).min(1.0);
                                c += fade * p.w_dir * (1.0 - hd.dot(&to) / n) / 2.0;
                            }
                        }
                        if let Some(om) = turning {
                            let to = rotation_toward(&ee.rotation, cand);
                            let n = to.norm();
                            if n > 1e-6 {
                                // 2·sin(θ/2) ≈ θ: the fade needs no more.
                                let fade = (2.0 * n / p.sigma_a).min(1.0);
                                c += fade * p.w_dir * (1.0 - om.dot(&to) / n) / 2.0;
                            }
                        }
                        self.costs[i] = c;
                        cmin = cmin.min(c);
                    }
                }
                for i in 0..self.candidates.len() {
                    let mut b = (1.0 - h) * self.belief[i] + h / n;
                    if moving {
                        b *= (-k * (self.costs[i] - cmin)).exp();
                    }
                    self.belief[i] = b;
                    sum += b;
                }
                self.normalise(sum);
            }
        }
        Ok(())
    }

    fn normalise(&mut self, sum: f64) {
        let n = self.belief.len() as f64;
        if sum.is_finite() && sum > 0.0 {
            for b in &mut self.belief {
                *b /= sum;
            }
        } else {
            for b in &mut self.belief {
                *b = 1.0 / n;
            }
        }
    }

    /// The confidences, summing to 1.
    pub fn confidence(&self) -> &[f64] {
        &self.belief
    }

    /// g*: the most confident grasp (the first of equals).
    pub fn best(&self) -> usize {
        let mut k = 0;
        for (i, b) in self.belief.iter().enumerate() {
            if *b > self.belief[k] + 1e-12 {
                k = i;
            }
        }
        k
    }

    /// The paper's Table VI quantities between candidate `i` and pose `ee`: |δroll|, |δpitch|,
    /// |δyaw| (deg) of the rotation from the grasp's nearest equivalent to `ee`, and δT (cm).
    pub fn table_six(&self, i: usize, ee: &Isometry3<f64>) -> [f64; 4] {
        let c = &self.candidates[i];
        let g = nearest_equivalent(&ee.rotation, c);
        let (r, p, y) = (g.inverse() * ee.rotation).euler_angles();
        let dt = (ee.translation.vector - c.position).norm();
        [
            r.abs().to_degrees(),
            p.abs().to_degrees(),
            y.abs().to_degrees(),
            dt * 100.0,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    fn cand(p: [f64; 3], rpy: [f64; 3], symmetry: Symmetry) -> Candidate {
        Candidate {
            position: Vector3::from(p),
            rotation: UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
            symmetry,
        }
    }

    fn pose(p: [f64; 3], r: UnitQuaternion<f64>) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), r)
    }

    #[test]
    fn flipped_approach_is_aligned_where_symmetric() {
        let c = cand(
            [0.4, 0.0, 0.1],
            [std::f64::consts::PI, 0.0, 0.3],
            Symmetry::Flip,
        );
        let flipped =
            c.rotation * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        assert!(alignment(&flipped, &c) < 1e-7);
        let none = Candidate {
            symmetry: Symmetry::None,
            ..c
        };
        assert!((alignment(&flipped, &none) - std::f64::consts::PI).abs() < 1e-7);
        let free = Candidate {
            symmetry: Symmetry::FreeYaw,
            ..c
        };
        let turned = c.rotation * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.1);
        assert!(alignment(&turned, &free) < 1e-7);
        assert!((alignment(&turned, &c) - 1.1).abs() < 1e-7);
        // Table VI against the nearest equivalent: zero for the flip.
        let t = IntentTracker::new(vec![c], IntentParams::default()).unwrap();
        let six = t.table_six(0, &pose([0.4, 0.0, 0.1], flipped));
        assert!(six.iter().all(|v| v.abs() < 1e-6), "{six:?}");
    }

    #[test]
    fn identical_candidates_share_confidence() {
        let a = cand([0.4, 0.1, 0.1], [0.0, 1.0, 0.0], Symmetry::Flip);
        let b = cand([0.5, -0.1, 0.2], [0.5, 0.2, 0.0], Symmetry::Flip);
        for mode in [Mode::Bayes, Mode::Paper] {
            let mut t = IntentTracker::new(
                vec![a, b, a],
                IntentParams {
                    mode,
                    ..Default::default()
                },
            )
            .unwrap();
            for k in 0..50 {
                let s = k as f64 / 49.0;
                t.update(
                    k as f64 * 0.05,
                    &pose([0.2 + 0.2 * s, 0.1 * s, 0.3 - 0.2 * s], a.rotation),
                )
                .unwrap();
            }
            let c = t.confidence();
            assert!((c[0] - c[2]).abs() < 1e-12, "{c:?}");
            assert!(c[0] > c[1]);
            assert!((c.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn stopping_decays_toward_uniform_and_time_must_not_go_back() {
        let a = cand([0.4, 0.1, 0.1], [0.0, 1.0, 0.0], Symmetry::Flip);
        let b = cand([0.4, -0.3, 0.1], [0.0, 1.0, 0.0], Symmetry::Flip);
        let mut t = IntentTracker::new(vec![a, b], IntentParams::default()).unwrap();
        for k in 0..40 {
            let s = k as f64 / 39.0;
            t.update(
                k as f64 * 0.05,
                &pose([0.2 + 0.2 * s, 0.1 * s, 0.1], a.rotation),
            )
            .unwrap();
        }
        let peak = t.confidence()[0];
        assert!(peak > 0.9);
        let still = pose([0.4, 0.1, 0.1], a.rotation);
        for k in 0..200 {
            t.update(2.0 + k as f64 * 0.1, &still).unwrap();
        }
        assert!(
            t.confidence()[0] < peak && t.confidence()[0] > 0.5,
            "{:?}",
            t.confidence()
        );
        assert!(matches!(
            t.update(1.0, &still),
            Err(IntentError::TimeOrder { .. })
        ));
        assert!(matches!(
            IntentTracker::new(vec![], IntentParams::default()),
            Err(IntentError::Empty)
        ));
    }
}
