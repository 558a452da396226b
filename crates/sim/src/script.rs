//! A scripted pick without the planner: to the pre-grasp in joint space, a straight approach,
//! the close, a straight lift. For the simulator's own sanity tests and for replaying a grasp
//! pose that did not come from `pick`.

use crate::SimError;
use nalgebra::{Isometry3, Translation3, Vector3};
use primgrasp_robot::{IkOptions, IkSolver, Robot};
use std::time::Duration;

/// A scripted pick's trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedPick {
    /// Positions every `dt_s`, rad.
    pub points: Vec<Vec<f64>>,
    /// Sample period, s.
    pub dt_s: f64,
    /// When the close is commanded (the arm holds still from then for the close duration), s.
    pub close_time_s: f64,
}

/// Rest-to-rest samples from `a` to `b` over `secs` (a cubic smoothstep), `a` excluded.
fn segment(a: &[f64], b: &[f64], secs: f64, dt: f64, out: &mut Vec<Vec<f64>>) {
    let n = ((secs / dt).ceil() as usize).max(1);
    for i in 1..=n {
        let s = i as f64 / n as f64;
        let s = s * s * (3.0 - 2.0 * s);
        out.push(a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect());
    }
}

/// Plans `start` → pre-grasp (`pregrasp_m` back along the approach) → `grasp_tool` → hold for
/// `close_duration_s` → lift `lift_m` straight up, at 100 Hz: joint moves at 0.4 rad/s of the
/// largest joint, Cartesian moves at 5 cm/s with IK every 5 mm. The IK is bounded by restart
/// counts, so a seed gives the same trajectory.
pub fn scripted_pick(
    robot: &Robot,
    start: &[f64],
    grasp_tool: &Isometry3<f64>,
    close_duration_s: f64,
    pregrasp_m: f64,
    lift_m: f64,
    seed: u64,
) -> Result<ScriptedPick, SimError> {
    let dt = 0.01;
    let mut ik = IkSolver::new(
        &robot.arm,
        IkOptions {
            budget: Duration::from_secs(5),
            max_attempts: 400,
            seed,
            ..IkOptions::default()
        },
    );
    let approach = grasp_tool.rotation * Vector3::z();
    let shifted = |p: &Isometry3<f64>, d: Vector3<f64>| {
        Isometry3::from_parts(Translation3::from(p.translation.vector + d), p.rotation)
    };
    let pre_pose = shifted(grasp_tool, -approach * pregrasp_m);
    let pre = ik
        .solve(&pre_pose, start)
        .map_err(|s| SimError::Trajectory(format!("no IK solution at the pre-grasp ({s:?})")))?;
    // Continuous joints the short way round from the start.
    let pre = robot.arm.nearest_turn(&pre, start);
    let mut points = vec![start.to_vec()];
    let span = start
        .iter()
        .zip(&pre)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    segment(start, &pre, (span / 0.4).max(0.5), dt, &mut points);
    let line = |ik: &mut IkSolver<'_>,
                from: &[f64],
                a: &Isometry3<f64>,
                d: Vector3<f64>,
                points: &mut Vec<Vec<f64>>|
     -> Result<Vec<f64>, SimError> {
        let steps = ((d.norm() / 0.005).ceil() as usize).max(1);
        let mut prev = from.to_vec();
        for k in 1..=steps {
            let target = shifted(a, d * (k as f64 / steps as f64));
            let q = ik.solve(&target, &prev).map_err(|s| {
                SimError::Trajectory(format!("no IK solution along a straight move ({s:?})"))
            })?;
            let q = robot.arm.nearest_turn(&q, &prev);
            let jump = q
                .iter()
                .zip(&prev)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if jump > 0.2 {
                return Err(SimError::Trajectory(format!(
                    "a {jump:.2} rad joint jump along a straight move (a wrist flip)"
                )));
            }
            segment(&prev, &q, 0.005 / 0.05, dt, points);
            prev = q;
        }
        Ok(prev)
    };
    let at_grasp = line(&mut ik, &pre, &pre_pose, approach * pregrasp_m, &mut points)?;
    let close_time_s = (points.len() - 1) as f64 * dt;
    for _ in 0..(close_duration_s / dt).ceil() as usize {
        points.push(at_grasp.clone());
    }
    line(
        &mut ik,
        &at_grasp,
        grasp_tool,
        Vector3::z() * lift_m,
        &mut points,
    )?;
    Ok(ScriptedPick {
        points,
        dt_s: dt,
        close_time_s,
    })
}
