//! `primgrasp eval grasps`: every view of the `eval primitives` set (the 30 household objects
//! and the YCB meshes, in the paper's poses) goes through detect → pick from Home → simulate;
//! and again with the grasps of the ground-truth primitive, which takes perception out.

use crate::eval::{object, poses, Entry, Pose};
use crate::pickcmd::run_pick;
use crate::pickcmd::{GraspSource, PickInput};
use crate::simcmd::{simulate, SimPlan, SimSetup};
use primgrasp_grasp::Gripper;
use primgrasp_plan::Plan;
use primgrasp_robot::Robot;
use primgrasp_sim::{LinkHulls, Outcome, ShapeCache, SimParams, SimScene};
use serde::Serialize;
use std::path::Path;

/// Plausible household masses, kg, of the catalogue's objects (YCB's published masses for the
/// YCB meshes: Calli et al., "The YCB Object and Model Set", IEEE RAM 2015).
pub fn mass_kg(name: &str) -> f64 {
    match name {
        "Al. foil box" => 0.25,
        "Apple (green)" => 0.15,
        "Apple (red)" => 0.18,
        "Band-aid box" => 0.05,
        "Cereals box" => 0.40,
        "Ceramic bowl" => 0.30,
        "Chocolate bar" => 0.10,
        "Chocolate box" => 0.25,
        "Coffeemate" => 0.40,
        "Cookies box" => 0.30,
        "Flashlight" => 0.15,
        "Glass1" => 0.20,
        "Glass2" => 0.25,
        "Hairbrush1" => 0.08,
        "Hairbrush2" => 0.10,
        "Mug1" | "Mug2" => 0.30,
        "Mustard" => 0.35,
        "Orange" => 0.18,
        "Plastic bowl" => 0.05,
        "Pringles can" => 0.20,
        "Ritz box" => 0.30,
        "Soap" => 0.12,
        "Soup can" => 0.35,
        "Tape" => 0.10,
        "Tennis ball" => 0.058,
        "Toothpaste" => 0.15,
        "Travel mug1" | "Travel mug2" => 0.30,
        "Wafers box" => 0.15,
        // YCB (Calli et al. 2015, Table I).
        "tomato_soup_can" => 0.349,
        "master_chef_can" => 0.414,
        "cracker_box" => 0.411,
        "sugar_box" => 0.514,
        "mustard_bottle" => 0.603,
        "tennis_ball" => 0.058,
        "baseball" => 0.148,
        "apple" => 0.068,
        "mug" => 0.118,
        "bowl" => 0.147,
        _ => 0.3,
    }
}

/// Which grasps a view was planned with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspMode {
    /// The detected primitive's grasps (the whole pipeline).
    Detected,
    /// The ground-truth primitive's grasps.
    GroundTruth,
}

/// One simulated view.
#[derive(Debug, Clone, Serialize)]
pub struct GraspView {
    /// Catalogue index.
    pub entry: usize,
    /// The object's name.
    pub name: &'static str,
    /// Yaw, degrees.
    pub yaw_deg: f64,
    /// Lying.
    pub lying: bool,
    /// Which grasps.
    pub mode: GraspMode,
    /// The simulated outcome (None: nothing could be planned).
    pub outcome: Option<Outcome>,
    /// The grasp's label (planned views).
    pub label: String,
    /// The simulator's sentence, or why nothing was planned.
    pub detail: String,
    /// The target's final height above its start, m.
    pub lift_height_m: f64,
    /// The planned grasp's `mu_required` (null: not planned, or it cannot hold).
    pub mu_required: Option<f64>,
    /// Candidate grasps of the view's objects (detected, or the ground truth's).
    pub grasps: usize,
    /// Of those, the ones feasibility let through (reach, IK, no collision at the grasp or
    /// pre-grasp): what a deeper grasp rule can cost.
    pub feasible: usize,
    /// The pick's wall time (detection, feasibility and planning), ms.
    pub pick_ms: f64,
}

/// Settings of `eval grasps`.
#[derive(Debug, Clone, Copy)]
pub struct GraspEvalParams<'a> {
    /// Views per pose configuration.
    pub runs: usize,
    /// Seed of the placement, noise and planning.
    pub seed: u64,
    /// The simulator's settings (μ, masses).
    pub sim: SimParams,
    /// The gripper (depth rule, timing).
    pub gripper: Gripper,
    /// The close time when fixed (None: the gripper's).
    pub close_time: Option<f64>,
    /// `PickParams::design_friction` (0: rank by joint distance alone).
    pub design_friction: f64,
    /// Also plan every view with the ground-truth primitive's grasps.
    pub ground_truth: bool,
    /// Write every view that is planned but not held here, as a scene file and its plan, so
    /// that `primgrasp simulate DIR/X.toml DIR/X.plan.json --html X.html` replays it.
    pub save_misses: Option<&'a Path>,
    /// Only the entries whose name contains this (`--only`). Every entry's placements and
    /// noise seeds are drawn all the same, so a view of a subset is the full run's view.
    pub only: Option<&'a str>,
}

/// Runs every view; deterministic in `p.seed`.
///
/// The placements and noise seeds are drawn first, in catalogue order (for every entry, also
/// those `p.only` leaves out, so that a subset's views are the full run's); then every view is
/// rendered, detected, planned and replayed on every core (rayon). Each planner has its own seed
/// (`PickParams::seed`) and each replay its own rapier world, so the results do not depend on
/// the number of threads or the order they run in.
pub fn run_grasps(
    entries: &[Entry],
    robot: &Robot,
    hulls: &LinkHulls,
    p: &GraspEvalParams<'_>,
    mesh_dir: &Path,
    progress: impl FnMut(usize, usize) + Send,
) -> anyhow::Result<Vec<GraspView>> {
    use rand::{Rng, SeedableRng};
    use rayon::prelude::*;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(p.seed);
    let modes: &[GraspMode] = if p.ground_truth {
        &[GraspMode::Detected, GraspMode::GroundTruth]
    } else {
        &[GraspMode::Detected]
    };
    // One task per placement: (entry, pose, jitter, noise seed).
    let mut tasks: Vec<(usize, Pose, [f64; 2], u64)> = Vec::new();
    for (ei, e) in entries.iter().enumerate() {
        let selected = p.only.is_none_or(|o| e.name.contains(o));
        for pose in poses(e) {
            for _ in 0..p.runs {
                let jitter = [rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02)];
                let noise_seed: u64 = rng.random();
                if selected {
                    tasks.push((ei, pose, jitter, noise_seed));
                }
            }
        }
    }
    let total = tasks.len() * modes.len();
    let progress = std::sync::Mutex::new((progress, 0usize));
    let tick = || {
        if let Ok(mut g) = progress.lock() {
            g.1 += 1;
            let done = g.1;
            (g.0)(done, total);
        }
    };
    let cache = std::sync::Mutex::new(ShapeCache::default());
    let start = robot.named("Home")?;
    let views: Vec<anyhow::Result<Vec<GraspView>>> = tasks
        .into_par_iter()
        .map(|(ei, pose, jitter, noise_seed)| {
            let e = &entries[ei];
            let mut o = object(e, pose, [0.45 + jitter[0], jitter[1]], mesh_dir);
            set_mass(&mut o, mass_kg(e.name));
            let spec = primgrasp_synth::SceneSpec {
                objects: vec![o],
                ..Default::default()
            };
            let scan = primgrasp_synth::render(&spec, noise_seed)?;
            let mut out = Vec::with_capacity(modes.len());
            for &mode in modes {
                let params = primgrasp_plan::PickParams {
                    close_time: p.close_time,
                    design_friction: p.design_friction,
                    ..Default::default()
                };
                let planner_seed = noise_seed % 1000;
                let input = PickInput {
                    cloud: scan.cloud.clone(),
                    camera: scan.base_from_camera,
                    robot: robot.clone(),
                    gripper: p.gripper,
                    start: start.clone(),
                    target: None,
                    params,
                    seed: planner_seed,
                    name: view_title(e.name, pose.yaw_deg, pose.lying),
                    grasp_source: match mode {
                        GraspMode::Detected => GraspSource::Detected,
                        GraspMode::GroundTruth => {
                            GraspSource::GroundTruth(scan.truth.objects.clone())
                        }
                    },
                    clearance: primgrasp_plan::DEFAULT_CLEARANCE_M,
                };
                let setup = SimSetup {
                    spec: spec.clone(),
                    input,
                };
                let (mut v, job) = plan_view(ei, e, pose, mode, setup, &cache);
                if let (None, Some(dir), GraspMode::Detected) = (&job, p.save_misses, mode) {
                    save_unplanned(dir, &v, &spec, &start, [noise_seed, planner_seed])?;
                }
                if let Some(job) = job {
                    finish_view(&mut v, &job, hulls, &p.sim);
                    if let (Some(dir), Some(o)) = (p.save_misses, v.outcome) {
                        if o != Outcome::Held {
                            save_miss(dir, &v, &job, robot, noise_seed)?;
                        }
                    }
                }
                tick();
                out.push(v);
            }
            Ok(out)
        })
        .collect();
    let mut all = Vec::with_capacity(total);
    for v in views {
        all.extend(v?);
    }
    Ok(all)
}

/// A planned view ready for its physics replay.
struct Job {
    setup: SimSetup,
    scene: SimScene,
    plan: Plan,
}

fn plan_view(
    ei: usize,
    e: &Entry,
    pose: Pose,
    mode: GraspMode,
    setup: SimSetup,
    cache: &std::sync::Mutex<ShapeCache>,
) -> (GraspView, Option<Job>) {
    let mut v = GraspView {
        entry: ei,
        name: e.name,
        yaw_deg: pose.yaw_deg,
        lying: pose.lying,
        mode,
        outcome: None,
        label: String::new(),
        detail: String::new(),
        lift_height_m: 0.0,
        mu_required: None,
        grasps: 0,
        feasible: 0,
        pick_ms: 0.0,
    };
    let planned = run_pick(&setup.input, true).map(|out| {
        use primgrasp_plan::AttemptOutcome;
        let rejected = out
            .attempts
            .iter()
            .filter(|a| matches!(a.outcome, AttemptOutcome::Rejected { .. }))
            .count();
        v.grasps = out.candidate_grasps;
        v.feasible = v.grasps.saturating_sub(rejected);
        v.pick_ms = out.total_ms;
        out.plan
    });
    match planned {
        Ok(Some(plan)) => match SimScene::new(
            &setup.spec,
            &mut cache.lock().unwrap_or_else(|e| e.into_inner()),
        ) {
            Ok(scene) => {
                v.label = plan.grasp.label.to_string();
                v.mu_required = plan
                    .grasp
                    .mu_required
                    .is_finite()
                    .then_some(plan.grasp.mu_required);
                return (v, Some(Job { setup, scene, plan }));
            }
            Err(err) => v.detail = format!("{err}"),
        },
        Ok(None) => v.detail = "nothing could be planned".into(),
        Err(err) => v.detail = format!("{err:#}"),
    }
    (v, None)
}

fn finish_view(v: &mut GraspView, job: &Job, hulls: &LinkHulls, sim: &SimParams) {
    match simulate(
        &job.setup,
        &job.scene,
        hulls,
        &SimPlan::from_plan(&job.plan),
        sim,
        "the plan",
    ) {
        Ok(r) => {
            v.outcome = Some(r.outcome);
            v.detail = r.detail;
            v.lift_height_m = r.lift_height_m;
        }
        Err(err) => {
            v.label.clear();
            v.detail = format!("{err:#}");
        }
    }
}

/// A view's name as the tables and files give it: `Soup can (yaw 45°, lying)`.
pub fn view_title(name: &str, yaw_deg: f64, lying: bool) -> String {
    format!(
        "{name} (yaw {yaw_deg}°{})",
        if lying { ", lying" } else { "" }
    )
}

/// The file stem of a saved miss: `soup_can-yaw45-lying-detected`.
pub fn miss_stem(v: &GraspView) -> String {
    let name: String = v
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    format!(
        "{}-yaw{}{}-{}",
        name.trim_matches('_'),
        v.yaw_deg,
        if v.lying { "-lying" } else { "" },
        match v.mode {
            GraspMode::Detected => "detected",
            GraspMode::GroundTruth => "ground_truth",
        }
    )
}

/// Writes a view's scene (its ground truth, as a synthetic scene file) and plan.
fn save_miss(
    dir: &Path,
    v: &GraspView,
    job: &Job,
    robot: &Robot,
    noise_seed: u64,
) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--save-misses {}: cannot create the folder", dir.display()))?;
    let stem = miss_stem(v);
    let scene = dir.join(format!("{stem}.toml"));
    let header = format!(
        "# eval grasps: {}, {:?} grasps, not held: {}\n# replay: primgrasp simulate {} {}\n\
         # the cloud it was planned on: primgrasp synth {} --seed {noise_seed} --out {stem}.pcd\n",
        view_title(v.name, v.yaw_deg, v.lying),
        v.mode,
        v.detail,
        scene.display(),
        dir.join(format!("{stem}.plan.json")).display(),
        scene.display(),
    );
    write_truth(&job.setup.spec, &scene, &header)?;
    let plan = crate::pickcmd::plan_json(robot, &job.plan, false);
    let path = dir.join(format!("{stem}.plan.json"));
    primgrasp_cloud::io::write_atomic(&path, serde_json::to_string_pretty(&plan)?.as_bytes())?;
    Ok(())
}

/// Writes a pick scene file (atomically), `header` (comment lines) first, that plans a rendered
/// ground truth again as a batch run did: the robot's `start`, the cloud rendered from `synth`
/// (a scene file beside it) with `noise_seed`, and the planner's seed.
pub(crate) fn write_pick_scene(
    path: &Path,
    header: &str,
    start: &[f64],
    synth: &str,
    noise_seed: u64,
    planner_seed: u64,
) -> anyhow::Result<()> {
    let start: Vec<String> = start.iter().map(|q| format!("{q:?}")).collect();
    // TOML's integers stop at 2^63 − 1; a larger seed is written as a string, which [cloud]
    // seed also takes.
    let noise = if i64::try_from(noise_seed).is_ok() {
        noise_seed.to_string()
    } else {
        format!("\"{noise_seed}\"")
    };
    let text = format!(
        "{header}\n[robot]\nstart = [{}]\n\n[cloud]\nsynth = \"{synth}\"\nseed = {noise}\n\n[planner]\nseed = {planner_seed}\n",
        start.join(", "),
    );
    primgrasp_cloud::io::write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// Writes a detected view that could not be planned into `dir`: `STEM.scene.toml` (the ground
/// truth) and `STEM.toml`, a pick scene file that plans it again (`primgrasp pick` says why
/// each grasp was rejected).
fn save_unplanned(
    dir: &Path,
    v: &GraspView,
    spec: &primgrasp_synth::SceneSpec,
    start: &[f64],
    [noise_seed, planner_seed]: [u64; 2],
) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--save-misses {}: cannot create the folder", dir.display()))?;
    let stem = miss_stem(v);
    let truth = dir.join(format!("{stem}.scene.toml"));
    let scene = dir.join(format!("{stem}.toml"));
    let header = format!(
        "# eval grasps: {}, {:?} grasps, not planned: {}\n",
        view_title(v.name, v.yaw_deg, v.lying),
        v.mode,
        v.detail,
    );
    write_truth(spec, &truth, &header)?;
    write_pick_scene(
        &scene,
        &format!(
            "{header}# plan it again as eval grasps did: primgrasp pick {}\n",
            scene.display()
        ),
        start,
        &format!("{stem}.scene.toml"),
        noise_seed,
        planner_seed,
    )
}

/// Writes a ground truth as a synthetic scene file (atomically), `header` (comment lines) first.
/// Mesh paths are relative to the scene file: written absolute, the file replays anywhere.
pub(crate) fn write_truth(
    spec: &primgrasp_synth::SceneSpec,
    scene: &Path,
    header: &str,
) -> anyhow::Result<()> {
    use anyhow::Context;
    let mut spec = spec.clone();
    for o in &mut spec.objects {
        if let primgrasp_synth::ObjectSpec::Mesh { path, .. } = o {
            if let Ok(abs) = std::fs::canonicalize(&*path) {
                *path = abs;
            }
        }
    }
    let text = toml::to_string(&spec)
        .with_context(|| format!("{}: cannot write the scene as TOML", scene.display()))?;
    primgrasp_cloud::io::write_atomic(scene, format!("{header}{text}").as_bytes())?;
    Ok(())
}

pub(crate) fn set_mass(o: &mut primgrasp_synth::ObjectSpec, m: f64) {
    use primgrasp_synth::ObjectSpec::*;
    match o {
        Sphere { mass, .. }
        | Cylinder { mass, .. }
        | Box { mass, .. }
        | Mug { mass, .. }
        | Bowl { mass, .. }
        | Mesh { mass, .. } => *mass = Some(m),
    }
}

/// The table of one mode: object, #views, #planned, #held, % held, and the count of each
/// failure cause; then the overall line. Returns the table and the held share of the planned
/// views, %.
pub fn table(entries: &[Entry], views: &[GraspView], mode: GraspMode) -> (String, f64) {
    use std::fmt::Write;
    let causes = &Outcome::ALL[1..];
    let mut s = String::from("| object | #views | #planned | #held | % held |");
    for c in causes {
        let _ = write!(s, " {} |", c.name());
    }
    s.push_str(" feasible / grasps |\n|---|---:|---:|---:|---:|");
    for _ in causes {
        s.push_str("---:|");
    }
    s.push_str("---:|\n");
    let (mut n_all, mut p_all, mut h_all) = (0, 0, 0);
    let (mut f_all, mut g_all) = (0, 0);
    let mut c_all = vec![0usize; causes.len()];
    for (ei, e) in entries.iter().enumerate() {
        let v: Vec<&GraspView> = views
            .iter()
            .filter(|v| v.entry == ei && v.mode == mode)
            .collect();
        if v.is_empty() {
            continue;
        }
        let planned = v.iter().filter(|v| v.outcome.is_some()).count();
        let held = v
            .iter()
            .filter(|v| v.outcome == Some(Outcome::Held))
            .count();
        let _ = write!(
            s,
            "| {} | {} | {} | {} | {:.0} |",
            e.name,
            v.len(),
            planned,
            held,
            100.0 * held as f64 / planned.max(1) as f64
        );
        for (k, c) in causes.iter().enumerate() {
            let n = v.iter().filter(|v| v.outcome == Some(*c)).count();
            c_all[k] += n;
            let _ = write!(s, " {} |", n);
        }
        let (f, g) = v
            .iter()
            .fold((0, 0), |(f, g), v| (f + v.feasible, g + v.grasps));
        let _ = writeln!(s, " {f} / {g} |");
        f_all += f;
        g_all += g;
        n_all += v.len();
        p_all += planned;
        h_all += held;
    }
    let rate = 100.0 * h_all as f64 / p_all.max(1) as f64;
    let _ = write!(
        s,
        "| **all** | {n_all} | {p_all} | {h_all} | **{rate:.1}** |"
    );
    for c in &c_all {
        let _ = write!(s, " {c} |");
    }
    let _ = writeln!(s, " {f_all} / {g_all} |");
    (s, rate)
}

/// Every view that was planned and not held, one line each.
pub fn misses(views: &[GraspView], mode: GraspMode) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    for v in views.iter().filter(|v| v.mode == mode) {
        match v.outcome {
            Some(Outcome::Held) => {}
            Some(o) => {
                let _ = writeln!(
                    s,
                    "- {}, {} grasp: {}: {}",
                    view_title(v.name, v.yaw_deg, v.lying),
                    v.label,
                    o.name(),
                    v.detail
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "- {}: not planned: {}",
                    view_title(v.name, v.yaw_deg, v.lying),
                    v.detail
                );
            }
        }
    }
    s
}
