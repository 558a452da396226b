//! `primgrasp bench ik`: TRAC-IK's protocol on the MICO (its README and `ik_tests.cpp`), k's
//! Jacobian solver on the same targets, and IK into grasp TSRs against IK to the exact grasp
//! poses.

use crate::robotcmd::load_robot;
use anyhow::Result;
use nalgebra::{Point3, Vector3};
use primgrasp_grasp::{grasps, Gripper};
use primgrasp_robot::ik::within_tolerance;
use primgrasp_robot::{IkOptions, IkSolver, Robot};
use primgrasp_shape::classify::{Primitive, Shape};
use primgrasp_shape::fit::{Cylinder, Sphere};
use primgrasp_shape::variation::PrimitiveKind;
use primgrasp_tsr::{grasp_tsr, TsrParams};
use rand::{Rng, SeedableRng};
use std::time::{Duration, Instant};

/// One solver's figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct IkRow {
    /// Solver.
    pub solver: String,
    /// Targets tried.
    pub targets: usize,
    /// Solved fraction, %.
    pub solved_pct: f64,
    /// Mean time over all solves, failures included, ms.
    pub mean_ms: f64,
    /// Median time, ms.
    pub median_ms: f64,
}

fn row(solver: &str, ok: usize, times: &mut [f64]) -> IkRow {
    let n = times.len().max(1);
    let mean = times.iter().sum::<f64>() / n as f64;
    times.sort_by(f64::total_cmp);
    IkRow {
        solver: solver.into(),
        targets: times.len(),
        solved_pct: 100.0 * ok as f64 / n as f64,
        mean_ms: mean,
        median_ms: times.get(times.len() / 2).copied().unwrap_or(0.0),
    }
}

/// TRAC-IK's protocol: `n` configurations uniform within the limits (continuous joints in
/// [−π, π]), FK, then IK from the mid-limits seed at 1e-5 with a 5 ms timeout.
pub fn protocol(robot: &Robot, n: usize, seed: u64) -> (IkRow, IkRow) {
    let mut sampler = IkSolver::new(
        &robot.arm,
        IkOptions {
            seed,
            ..IkOptions::default()
        },
    );
    let targets: Vec<_> = (0..n)
        .map(|_| robot.arm.fk(&sampler.random_config()))
        .collect();
    let mid = robot.arm.mid();
    let mut ik = IkSolver::new(
        &robot.arm,
        IkOptions {
            seed: seed ^ 1,
            ..IkOptions::default()
        },
    );
    let (mut ok, mut times) = (0, Vec::with_capacity(n));
    for t in &targets {
        let s = Instant::now();
        let r = ik.solve(t, &mid);
        times.push(s.elapsed().as_secs_f64() * 1e3);
        ok += r.is_ok() as usize;
    }
    let ours = row("primgrasp LM + restarts", ok, &mut times);

    // k's JacobianIkSolver on the same chain and targets (no restarts, no timeout of its own:
    // 500 iterations at most, then checked with the same 1e-5 twist test).
    use k::InverseKinematicsSolver;
    let chain = robot.k_chain();
    let tip = chain.find_link(robot.tip_link());
    let (mut ok, mut times) = (0, Vec::with_capacity(n));
    if let Some(tip) = tip {
        let arm = k::SerialChain::from_end(tip);
        let solver = k::JacobianIkSolver::new(1e-5, 1e-5, 0.5, 500);
        for t in &targets {
            arm.set_joint_positions_clamped(&mid);
            let s = Instant::now();
            let r = solver.solve(&arm, t);
            times.push(s.elapsed().as_secs_f64() * 1e3);
            if r.is_ok() {
                let q = arm.joint_positions();
                ok += within_tolerance(&robot.arm.fk(&q), t, 1e-5) as usize;
            }
        }
    }
    (ours, row("k 0.32 JacobianIkSolver", ok, &mut times))
}

/// Grasps of analytic primitives placed at random over the table in front of the robot.
fn grasp_set(n_objects: usize, seed: u64) -> Vec<(primgrasp_grasp::Grasp, Shape)> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let g = Gripper::MICO;
    let mut out = Vec::new();
    for k in 0..n_objects {
        let x = rng.random_range(0.25..0.65);
        let y = rng.random_range(-0.4..0.4);
        let shape = match k % 2 {
            0 => {
                let (r, h) = (rng.random_range(0.025..0.045), rng.random_range(0.08..0.20));
                let c = Point3::new(x, y, h / 2.0);
                Shape {
                    kind: PrimitiveKind::Cylinder,
                    delta: 0.0,
                    table_one: PrimitiveKind::Cylinder,
                    primitive: Primitive::Cylinder {
                        cylinder: Cylinder {
                            point: c,
                            axis: Vector3::z(),
                            radius: r,
                        },
                        centroid: c,
                        middle: c,
                        height: h,
                        upright: true,
                        protrusion: None,
                    },
                    scores: [None, None, None],
                    cylinder_fit: None,
                }
            }
            _ => {
                let r = rng.random_range(0.03..0.05);
                Shape {
                    kind: PrimitiveKind::Sphere,
                    delta: 0.0,
                    table_one: PrimitiveKind::Sphere,
                    primitive: Primitive::Sphere(Sphere {
                        center: Point3::new(x, y, r),
                        radius: r,
                    }),
                    scores: [None, None, None],
                    cylinder_fit: None,
                }
            }
        };
        for gr in grasps(&shape, &g) {
            out.push((gr, shape.clone()));
        }
    }
    out
}

/// IK to the exact grasp pose against IK into the grasp's TSR, same budget.
pub fn tsr_vs_exact(
    robot: &Robot,
    n_objects: usize,
    budget: Duration,
    seed: u64,
) -> (IkRow, IkRow) {
    let set = grasp_set(n_objects, seed);
    let mid = robot.arm.mid();
    let opts = IkOptions {
        budget,
        seed,
        ..IkOptions::default()
    };
    let mut ik = IkSolver::new(&robot.arm, opts);
    let (mut ok_e, mut t_e) = (0, Vec::new());
    let (mut ok_t, mut t_t) = (0, Vec::new());
    let p = TsrParams::default();
    for (g, s) in &set {
        let s0 = Instant::now();
        ok_e += ik.solve(&g.base_from_tool, &mid).is_ok() as usize;
        t_e.push(s0.elapsed().as_secs_f64() * 1e3);
        let Ok(tsr) = grasp_tsr(g, s, &p) else {
            continue;
        };
        let s0 = Instant::now();
        let r = ik.solve_projected(|t| tsr.nearest(t, 1.0).1, &mid);
        t_t.push(s0.elapsed().as_secs_f64() * 1e3);
        if let Ok(q) = r {
            ok_t += tsr.contains(&robot.arm.fk(&q), 1e-4) as usize;
        }
    }
    (
        row(
            &format!("exact grasp pose ({} ms budget)", budget.as_millis()),
            ok_e,
            &mut t_e,
        ),
        row(
            &format!("into the grasp TSR ({} ms budget)", budget.as_millis()),
            ok_t,
            &mut t_t,
        ),
    )
}

/// Prints the table.
pub fn run(robot_dir: Option<&std::path::Path>, samples: usize, json: bool) -> Result<()> {
    let robot = load_robot(robot_dir)?;
    let (ours, kk) = protocol(&robot, samples, 0);
    let (exact, tsr) = tsr_vs_exact(&robot, (samples / 20).max(20), Duration::from_millis(5), 0);
    let rows = [ours, kk, exact, tsr];
    if json {
        for r in &rows {
            println!("{}", serde_json::to_string(r)?);
        }
        return Ok(());
    }
    println!("TRAC-IK protocol on {} ({} random configurations within the limits, continuous joints in [−π, π]; seed = mid-limits; 1e-5 twist tolerance; 5 ms timeout; 1 thread)", robot.tip_link(), samples);
    println!("| solver | targets | solved | mean | median |");
    println!("|---|---:|---:|---:|---:|");
    for (i, r) in rows.iter().enumerate() {
        if i == 2 {
            println!("\nGrasps of random upright cylinders and spheres over the table (from mid-limits, 5 ms budget, no collision checks)");
            println!("| solver | targets | solved | mean | median |");
            println!("|---|---:|---:|---:|---:|");
        }
        println!(
            "| {} | {} | {:.2} % | {:.3} ms | {:.3} ms |",
            r.solver, r.targets, r.solved_pct, r.mean_ms, r.median_ms
        );
    }
    Ok(())
}
