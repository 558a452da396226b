//! `primgrasp bench`: times the pipeline's stages on synthetic and real clouds and prints a table
//! of medians. Each input runs in a child process of its own, so the peak resident memory it
//! reports (Linux `VmHWM`) belongs to that input alone.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use primgrasp_segment::{SegmentParams, Timings};
use primgrasp_synth::{render, SceneSpec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to benchmark.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq)]
pub enum Target {
    /// Cloud loading and segmentation (paper §III).
    Segment,
    /// Segmentation plus shape primitives and grasps (paper §IV).
    Detect,
    /// IK: TRAC-IK's protocol, k's solver, and IK into grasp TSRs against exact grasp poses.
    Ik,
    /// Pick planning on scenes/pick, one collision check, and the openrr-planner anchor's query.
    Pick,
    /// Intent-tracker updates per second with 20 candidate grasps.
    Intent,
    /// Drawing the pictures: render and PNG at 640×480 and 1280×720, and the HTML page.
    Render,
    /// The physics replay of each pick scene's plan: wall time per simulated pick, and how much
    /// faster than real time.
    Sim,
}

/// `primgrasp bench` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// What to time.
    #[arg(value_enum)]
    pub target: Target,
    /// Clouds to time; `synthetic` is the built-in default scene. Default: `synthetic`, plus the
    /// clouds in ../shared/data/clouds when that folder exists.
    pub inputs: Vec<String>,
    /// Timed runs per input (after one warm-up).
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
    /// Run one input in this process and print a JSON line (used by the parent).
    #[arg(long, hide = true)]
    pub child: bool,
    /// Print the table as JSON lines.
    #[arg(long)]
    pub json: bool,
    /// `bench ik`: random configurations of the TRAC-IK protocol.
    #[arg(long, default_value_t = 10_000)]
    pub samples: usize,
    /// `bench ik`: robot folder (default robots/mico, else the built-in MICO).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Pinhole intrinsics of depth PNG inputs: fx,fy,cx,cy (pixels).
    #[arg(long)]
    pub intrinsics: Option<String>,
    /// Depth PNG units, metres per count.
    #[arg(long, default_value_t = 0.001)]
    pub depth_scale: f64,
    /// Threads for the per-object stages of segmentation and detection (rayon): 1 (the
    /// default) gives the one-thread figures the targets are stated in; 0 uses every core.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

/// The rayon pool's size for `--threads` (0: every core), set once for the process.
fn set_threads(threads: usize) -> usize {
    let n = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    // Fails only when the global pool was already built, with the size it has.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global();
    rayon::current_num_threads()
}

fn threads_label(n: usize) -> String {
    if n == 1 {
        "1 thread".into()
    } else {
        format!("{n} threads")
    }
}

/// The medians of one input.
#[derive(Debug, Serialize, Deserialize)]
pub struct BenchRow {
    /// Input name.
    pub input: String,
    /// Points in the cloud.
    pub points: usize,
    /// Objects found.
    pub objects: usize,
    /// Runs timed.
    pub runs: usize,
    /// Median load time, ms (0 for the in-memory synthetic frame).
    pub load_ms: f64,
    /// Median depth cut and f64 copy, ms.
    #[serde(default)]
    pub prepare_ms: f64,
    /// Median stage times, ms.
    pub plane_ms: f64,
    /// See `plane_ms`.
    pub prism_ms: f64,
    /// See `plane_ms`.
    pub clustering_ms: f64,
    /// See `plane_ms`.
    pub filtering_ms: f64,
    /// Median shape analysis and grasps, all objects, ms (`detect` only; 0 for `segment`).
    #[serde(default)]
    pub detection_ms: f64,
    /// Median total (load excluded), ms.
    pub total_ms: f64,
    /// Peak resident memory of the process, MB.
    pub peak_rss_mb: f64,
}

/// The default real clouds, when ../shared is beside the checkout.
pub fn shared_clouds() -> Vec<PathBuf> {
    let dir = Path::new("../shared/data/clouds");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e == "pcd"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Median of a slice (upper median for even lengths).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn run_child(input: &str, runs: usize, target: Target, a: &BenchArgs) -> Result<BenchRow> {
    let read = || {
        crate::input::load_cloud(
            Path::new(input),
            a.intrinsics.as_deref(),
            a.depth_scale,
            crate::input::Pick::default(),
        )
    };
    let (cloud, pose, synthetic) = if input == "synthetic" {
        let scan = render(&SceneSpec::builtin("default")?, 1)?;
        (scan.cloud, Some(scan.base_from_camera), true)
    } else {
        (read()?, None, false)
    };
    let params = SegmentParams::default();
    let shape = primgrasp_shape::classify::ShapeParams::default();
    let gripper = primgrasp_grasp::Gripper::MICO;
    let mut load = Vec::new();
    let mut det_ms = Vec::new();
    let mut t: Vec<Timings> = Vec::new();
    let mut objects = 0;
    // The frames of a stream: one workspace for all runs.
    let mut ws = primgrasp_segment::SegmentWorkspace::default();
    for i in 0..=runs {
        let l = if synthetic {
            0.0
        } else {
            let s = Instant::now();
            let c = read()?;
            std::hint::black_box(&c);
            s.elapsed().as_secs_f64() * 1e3
        };
        let (scene, d) = match target {
            Target::Segment
            | Target::Ik
            | Target::Pick
            | Target::Intent
            | Target::Render
            | Target::Sim => (
                primgrasp_segment::segment_with(&mut ws, &cloud, pose.as_ref(), &params)
                    .with_context(|| input.to_string())?,
                0.0,
            ),
            Target::Detect => {
                let (s, _, d) = crate::pipeline::detect_with(
                    &mut ws,
                    &cloud,
                    pose.as_ref(),
                    &params,
                    &shape,
                    &gripper,
                )
                .with_context(|| input.to_string())?;
                (s, d)
            }
        };
        objects = scene.objects.len();
        if i > 0 {
            load.push(l);
            det_ms.push(d);
            let mut tt = scene.timings;
            tt.total += d;
            t.push(tt);
        }
    }
    let m = |f: fn(&Timings) -> f64| median(&t.iter().map(f).collect::<Vec<_>>());
    Ok(BenchRow {
        input: input.into(),
        points: cloud.len(),
        objects,
        runs,
        load_ms: median(&load),
        prepare_ms: m(|t| t.prepare),
        plane_ms: m(|t| t.plane),
        prism_ms: m(|t| t.prism),
        clustering_ms: m(|t| t.clustering),
        filtering_ms: m(|t| t.filtering),
        detection_ms: median(&det_ms),
        total_ms: m(|t| t.total),
        peak_rss_mb: peak_rss_mb(),
    })
}

/// Runs `primgrasp bench`.
pub fn run(a: BenchArgs, quiet: bool) -> Result<()> {
    if a.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let threads = set_threads(a.threads);
    if a.target == Target::Intent {
        return crate::intentcmd::bench_intent();
    }
    if a.target == Target::Render {
        return crate::benchrender::run(a.runs, quiet);
    }
    if a.target == Target::Pick {
        return crate::benchpick::run(a.runs, quiet, &threads_label(threads));
    }
    if a.target == Target::Sim {
        return bench_sim(a.runs, quiet);
    }
    if a.target == Target::Ik {
        if a.samples == 0 {
            bail!("--samples must be at least 1");
        }
        return crate::benchik::run(a.robot.as_deref(), a.samples, a.json);
    }
    if a.child {
        let input = a.inputs.first().context("--child needs one input")?;
        println!(
            "{}",
            serde_json::to_string(&run_child(input, a.runs, a.target, &a)?)?
        );
        return Ok(());
    }
    let mut inputs = a.inputs.clone();
    if inputs.is_empty() {
        inputs.push("synthetic".into());
        let shared = shared_clouds();
        if shared.is_empty() {
            eprintln!("note: ../shared/data/clouds not found; timing the synthetic frame only");
        }
        inputs.extend(shared.into_iter().map(|p| p.display().to_string()));
    }
    let exe = std::env::current_exe()?;
    let target = match a.target {
        Target::Segment => "segment",
        Target::Detect => "detect",
        Target::Ik => "ik",
        Target::Pick => "pick",
        Target::Intent => "intent",
        Target::Render => "render",
        Target::Sim => "sim",
    };
    if !a.json {
        println!(
            "{target}, median of {} runs, {} (ms; load excluded from total)",
            a.runs,
            threads_label(threads)
        );
        println!("| input | points | objects | load | prepare | plane | prism | clusters | ROR+MLS | detection | total | peak RSS (MB) |");
        println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    }
    let mut totals = Vec::new();
    let mut progress = crate::progress::Progress::new(
        &format!("bench {target}"),
        "inputs",
        inputs.len() as u64,
        quiet || a.json,
    );
    for input in &inputs {
        progress.inc();
        let mut cmd = std::process::Command::new(&exe);
        cmd.args([
            "bench",
            target,
            input,
            "--child",
            "--runs",
            &a.runs.to_string(),
            "--depth-scale",
            &a.depth_scale.to_string(),
            "--threads",
            &threads.to_string(),
        ]);
        if let Some(k) = &a.intrinsics {
            cmd.args(["--intrinsics", k]);
        }
        let out = cmd
            .output()
            .with_context(|| format!("running the benchmark child for {input}"))?;
        if !out.status.success() {
            // The child's own `error:` sentence, once.
            let last = crate::process::last_line(&out.stderr);
            bail!("{}", last.trim_start_matches("error: "));
        }
        let row: BenchRow = serde_json::from_slice(&out.stdout)
            .with_context(|| format!("{input}: child output"))?;
        totals.push(row.total_ms);
        if a.json {
            println!("{}", serde_json::to_string(&row)?);
        } else {
            let name = Path::new(&row.input)
                .file_stem()
                .map_or(row.input.clone(), |s| s.to_string_lossy().into_owned());
            println!(
                "| {name} | {} | {} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | **{:.1}** | {:.0} |",
                row.points,
                row.objects,
                row.load_ms,
                row.prepare_ms,
                row.plane_ms,
                row.prism_ms,
                row.clustering_ms,
                row.filtering_ms,
                row.detection_ms,
                row.total_ms,
                row.peak_rss_mb
            );
        }
    }
    progress.finish();
    if !a.json && totals.len() > 1 {
        println!(
            "median total over {} inputs: {:.1} ms",
            totals.len(),
            median(&totals)
        );
    }
    Ok(())
}

/// `bench sim`: each pick scene with ground truth planned once, then simulated `runs` times.
fn bench_sim(runs: usize, quiet: bool) -> Result<()> {
    use crate::simcmd::{sim_params, sim_setup, simulate, SimPlan};
    let dir = Path::new("scenes/pick");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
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
        "sim, median of {runs} runs per scene after one warm-up, 1 thread (the plan is made once)"
    );
    println!("| scene | outcome | simulated (s) | wall (ms) | × real time |");
    println!("|---|---|---:|---:|---:|");
    let mut progress =
        crate::progress::Progress::new("bench sim", "scenes", files.len() as u64, quiet);
    let (mut walls, mut ratios) = (Vec::new(), Vec::new());
    for f in &files {
        progress.inc();
        let Ok(setup) = sim_setup(f, None) else {
            continue;
        };
        let out = crate::pickcmd::run_pick(&setup.input, true)?;
        let Some(plan) = &out.plan else {
            continue;
        };
        let plan = SimPlan::from_plan(plan);
        let mut params = sim_params(&setup.input, 0.6, 1.0)?;
        params.frame_every_s = 0.0;
        let hulls = primgrasp_sim::LinkHulls::load(&setup.input.robot)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let scene = primgrasp_sim::SimScene::new(&setup.spec, &mut Default::default())?;
        let mut t = Vec::with_capacity(runs);
        let mut last = None;
        for i in 0..=runs {
            let t0 = Instant::now();
            let r = simulate(&setup, &scene, &hulls, &plan, &params, "the plan")?;
            if i > 0 {
                t.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            last = Some(r);
        }
        let Some(r) = last else { continue };
        let ms = median(&t);
        let ratio = r.duration_s / (ms / 1e3);
        walls.push(ms);
        ratios.push(ratio);
        println!(
            "| {} | {} | {:.1} | {ms:.0} | {ratio:.0} |",
            f.file_stem().and_then(|s| s.to_str()).unwrap_or("?"),
            r.outcome.name(),
            r.duration_s
        );
    }
    progress.finish();
    println!(
        "median over scenes: {:.0} ms per simulated pick, {:.0}× real time",
        median(&walls),
        median(&ratios)
    );
    Ok(())
}
