//! `primgrasp bench pick`: medians over seeds per pick scene (RRT-Connect, smoothing, the
//! whole pick), the cost of one collision check, and the openrr-planner anchor's query planned
//! by primgrasp (same start, goal, table and obstacle), with the share of paths that clip at
//! 0.01 rad.

use crate::pickcmd::{run_pick, scene_input};
use anyhow::Result;
use nalgebra::{Isometry3, Vector3};
use primgrasp_plan::traj::{densify, lerp};
use primgrasp_robot::Robot;
use primgrasp_world::{ObstacleKind, RobotCollider, World};
use rand::{Rng, SeedableRng};
use std::path::Path;
use std::time::Instant;

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Peak resident memory of this process, MB (Linux VmHWM).
fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// The anchor's scene: table top at z = 0 (1.2 × 1.6 × 0.05 m at (0.4, 0, −0.025)) and the
/// 0.1 × 0.1 × 0.25 m obstacle at (0.45, 0, 0.125).
pub fn anchor_world() -> World {
    let mut w = World::default();
    w.add_box(
        ObstacleKind::Table,
        &Isometry3::translation(0.4, 0.0, -0.025),
        &Vector3::new(0.6, 0.8, 0.025),
    );
    w.add_box(
        ObstacleKind::Object(0),
        &Isometry3::translation(0.45, 0.0, 0.125),
        &Vector3::new(0.05, 0.05, 0.125),
    );
    w
}

/// The anchor's start (Home) and goal, wrapped into primgrasp's joint bounds.
pub fn anchor_query(robot: &Robot) -> (Vec<f64>, Vec<f64>) {
    let mut start = vec![4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233];
    let mut goal = vec![
        3.264963803530426,
        4.419947245650163,
        1.6167494856544473,
        3.925378566748512,
        1.5914252250090806,
        0.10059715269778918,
    ];
    robot.arm.enforce_limits(&mut start);
    robot.arm.enforce_limits(&mut goal);
    (start, goal)
}

fn free(
    robot: &Robot,
    collider: &RobotCollider,
    world: &World,
    q: &[f64],
    poses: &mut Vec<Isometry3<f64>>,
) -> bool {
    robot.arm.within_limits(q, 1e-9) && {
        robot.tree.link_poses(q, poses);
        collider
            .first_contact(poses, world, &|_, _| false)
            .is_none()
    }
}

/// Runs the benchmark and prints its tables.
pub fn run(seeds: usize, quiet: bool, threads: &str) -> Result<()> {
    let dir = Path::new("scenes/pick");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| anyhow::anyhow!("{}: {e} (run from the repository root)", dir.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    primgrasp_ompl_sys::load()?;
    primgrasp_ompl_sys::set_log_level(primgrasp_ompl_sys::log::ERROR);
    primgrasp_ompl_sys::set_seed(1);
    println!(
        "pick, medians over {seeds} seeds per scene, {threads} (ms; scene rendering excluded)"
    );
    println!("| scene | planned | invalid | detect | feasibility | RRT-Connect | approach + lift | smoothing | pick total |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut all_rrt = Vec::new();
    let mut all_smooth = Vec::new();
    let mut all_total = Vec::new();
    let mut progress =
        crate::progress::Progress::new("bench pick", "scenes", files.len() as u64, quiet);
    for f in &files {
        progress.inc();
        let spec = crate::pickcmd::PickScene::read(f)?;
        if spec.expect.as_ref().is_some_and(|e| e.outcome == "no_pick") {
            continue;
        }
        let (mut det, mut fe, mut rrt, mut cart, mut sm, mut tot) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        let (mut ok, mut invalid) = (0, 0);
        for seed in 0..seeds as u64 {
            let mut inp = scene_input(f, Some(seed))?.0;
            inp.seed = seed;
            let out = run_pick(&inp, true)?;
            if let Some(p) = &out.plan {
                // Every plan goes through the independent validator (outside the timings); an
                // invalid one is not counted as planned.
                let r = crate::validate::validate_plan(
                    &inp,
                    &out.scene,
                    p,
                    crate::validate::DEFAULT_MARGIN_M,
                )?;
                if !r.problems.is_empty() {
                    invalid += 1;
                    if !quiet {
                        eprintln!(
                            "{}: seed {seed}: invalid plan: {}",
                            f.display(),
                            r.problems[0]
                        );
                    }
                    continue;
                }
                ok += 1;
                det.push(out.detect_ms);
                fe.push(p.times.feasibility_ms);
                rrt.push(p.times.rrt_ms);
                cart.push(p.times.cartesian_ms);
                sm.push(p.times.smoothing_ms);
                tot.push(out.total_ms);
            }
        }
        all_rrt.extend(rrt.iter().copied());
        all_smooth.extend(sm.iter().copied());
        all_total.extend(tot.iter().copied());
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        println!(
            "| {name} | {ok}/{seeds} | {invalid} | {:.1} | {:.1} | {:.2} | {:.2} | {:.1} | **{:.1}** |",
            median(&mut det),
            median(&mut fe),
            median(&mut rrt),
            median(&mut cart),
            median(&mut sm),
            median(&mut tot)
        );
    }
    progress.finish();
    println!(
        "all scenes: RRT-Connect {:.2} ms, smoothing {:.1} ms, pick {:.1} ms (medians); peak RSS {:.0} MB",
        median(&mut all_rrt),
        median(&mut all_smooth),
        median(&mut all_total),
        peak_rss_mb()
    );

    // One collision check, robot against the anchor's scene (self-collision included).
    let robot = crate::robotcmd::load_robot(None)?;
    let collider = RobotCollider::new(&robot);
    let world = anchor_world();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(12345);
    let qs: Vec<Vec<f64>> = (0..100_000)
        .map(|_| {
            (0..6)
                .map(|i| rng.random_range(robot.arm.lower[i]..=robot.arm.upper[i]))
                .collect()
        })
        .collect();
    let mut poses = Vec::new();
    let t = Instant::now();
    let mut hits = 0;
    for q in &qs {
        hits += !free(&robot, &collider, &world, q, &mut poses) as usize;
    }
    let per_check = t.elapsed().as_secs_f64() * 1e6 / qs.len() as f64;
    println!(
        "\none collision check (FK of every link + robot vs table, obstacle and itself), 100,000 random configurations: {per_check:.2} µs ({:.1} % in collision)",
        100.0 * hits as f64 / qs.len() as f64
    );

    // The anchor's query.
    let (start, goal) = anchor_query(&robot);
    let mut times = Vec::new();
    let mut clip = 0;
    let mut clip_coarse = 0;
    let mut solved = 0;
    let runs = 50;
    for _ in 0..runs {
        let w2 = world.clone();
        let r2 = robot.clone();
        let c2 = collider.clone();
        let valid = move |q: &[f64]| {
            let mut p = Vec::new();
            free(&r2, &c2, &w2, q, &mut p)
        };
        let t = Instant::now();
        let mut p =
            primgrasp_ompl_sys::RrtConnect::new(&robot.arm.lower, &robot.arm.upper, 0.01, valid)?;
        p.set_start(&start)?;
        p.add_goal_state(&goal)?;
        let sol = p.solve(1.0, 0.02);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        if sol.status == primgrasp_ompl_sys::Status::Exact {
            solved += 1;
            times.push(ms);
            let dense = densify(&sol.path, 0.01);
            clip_coarse += dense
                .iter()
                .any(|q| !free(&robot, &collider, &world, q, &mut poses))
                as usize;
            let clips = dense.windows(2).any(|w| {
                (0..=4).any(|k| {
                    !free(
                        &robot,
                        &collider,
                        &world,
                        &lerp(&w[0], &w[1], k as f64 / 4.0),
                        &mut poses,
                    )
                })
            });
            clip += clips as usize;
        }
    }
    println!(
        "\nopenrr-planner anchor's query (Home → its goal, table + 0.25 m box), primgrasp RRT-Connect + OMPL simplifier at 0.01 rad, {runs} runs: {solved}/{runs} solved, median {:.2} ms; paths that clip: {clip_coarse}/{solved} at a 0.01 rad re-check, {clip}/{solved} at 0.0025 rad",
        median(&mut times)
    );
    Ok(())
}
