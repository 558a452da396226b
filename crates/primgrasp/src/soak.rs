//! `primgrasp eval soak`: random pick scenes, every plan checked by the independent validator.
//!
//! Each scene draws, from its own seed: 1–4 objects of the `eval primitives` catalogue (the YCB
//! meshes too when `../shared/data/meshes` is there) in random poses (yaw, lying where the object
//! can lie) and places on the table, at least 14 cm apart; the table's height (0 to 8 cm under
//! the robot's base); and a start configuration: Home with every joint moved by up to ±0.6 rad,
//! clamped to the URDF's limits, and the continuous joints turned a whole turn either way in
//! about a third of the scenes (so starts beyond ±π are included). Each scene is rendered with
//! the Kinect noise model, detected and planned from that start; every plan goes through
//! [`crate::validate`] (at its default 5 mm margin on the command line).
//!
//! With [`SoakParams::simulate`] (`eval soak --simulate`) every plan is also replayed in the
//! physics simulator (crates/sim) on the scene's ground truth, each object at its household
//! mass ([`crate::evalgrasps::mass_kg`]): whether the pick holds on scenes the grasp evaluation
//! never poses, with neighbours that an arm or a finger can push (`disturbed`, `collision`).

use crate::eval::{catalogue, mesh_catalogue, object, poses, Entry};
use crate::pickcmd::{run_pick, GraspSource, PickInput};
use crate::simcmd::{SimPlan, SimSetup};
use primgrasp_robot::Robot;
use primgrasp_sim::{LinkHulls, Outcome, ShapeCache, SimParams, SimScene};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// What became of one soak scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "outcome")]
pub enum SoakOutcome {
    /// Planned, and the independent validator passed the plan.
    Valid {
        /// The least clearance guaranteed along the whole motion, m.
        clearance_m: f64,
    },
    /// Planned, but the independent validator found problems (the soak's target: none).
    Invalid {
        /// The first problem.
        problem: String,
        /// The least clearance measured at a sample, m (0 or less: a collision).
        min_clearance_m: f64,
    },
    /// Nothing planned: the last grasp tried's outcome code (`out_of_reach`, `transit`, …), or
    /// `error` when detection itself failed.
    NotPlanned {
        /// The code.
        cause: String,
        /// Its sentence.
        detail: String,
    },
}

/// One soak scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakScene {
    /// The scene's index; its seed is the soak's seed plus this.
    pub index: usize,
    /// Its seed (`eval soak --scenes 1 --seed S` draws it again; `--save-misses` names its
    /// files `soak-S.*`).
    pub seed: u64,
    /// The objects' names.
    pub objects: Vec<String>,
    /// The table top's height in the base frame, m.
    pub table_z: f64,
    /// The start configuration, rad.
    pub start: Vec<f64>,
    /// Its continuous joints turned a whole turn past Home's readings.
    pub turned: bool,
    /// How it ended.
    #[serde(flatten)]
    pub outcome: SoakOutcome,
    /// The physics replay of the plan ([`SoakParams::simulate`]; absent when not asked for or
    /// nothing was planned).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sim: Option<SoakSim>,
}

/// The physics replay of one soak plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoakSim {
    /// The outcome (`held`, or the failure cause).
    pub outcome: Outcome,
    /// The simulator's sentence.
    pub detail: String,
    /// The planned grasp's label.
    pub label: String,
    /// The target (the object nearest the grasp point), as `objects` names it.
    pub target: String,
    /// The target's final height above its start, m.
    pub lift_height_m: f64,
    /// The farthest any other object moved, m.
    pub max_other_displacement_m: f64,
    /// The friction coefficient the grasp needs as the plan executes it (the plan's
    /// `executed_mu_required`; null where the score has no answer).
    pub mu_required: f64,
}

/// One drawn soak scene.
pub struct SoakDraw {
    /// The ground truth (each object at its household mass) and the pick input planned on
    /// its scan.
    pub setup: SimSetup,
    /// The objects' names, in the ground truth's order.
    pub names: Vec<String>,
    /// The table top's height in the base frame, m.
    pub table_z: f64,
    /// The start's continuous joints turned a whole turn.
    pub turned: bool,
    /// The scan's noise seed.
    pub noise_seed: u64,
}

/// Soak scene `seed` (what [`run`] plans as scene `seed - run's seed`).
pub fn scene(robot: &Robot, mesh_dir: &Path, seed: u64) -> anyhow::Result<SoakDraw> {
    let mut entries = catalogue();
    entries.extend(mesh_catalogue(mesh_dir));
    scene_input(robot, &entries, mesh_dir, seed)
}

/// The least clearance between two objects' footprints on a soak table, m.
pub const MIN_GAP_M: f64 = 0.01;

fn scene_input(
    robot: &Robot,
    entries: &[Entry],
    mesh_dir: &Path,
    seed: u64,
) -> anyhow::Result<SoakDraw> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let n = rng.random_range(1..=4usize);
    let table_z = -rng.random_range(0.0..0.08);
    let mut objects = Vec::new();
    let mut names = Vec::new();
    let mut placed: Vec<[f64; 2]> = Vec::new();
    let mut feet = Vec::new();
    let mut tries = 0;
    while objects.len() < n && tries < 200 {
        tries += 1;
        let e = &entries[rng.random_range(0..entries.len())];
        let ps = poses(e);
        let pose = ps[rng.random_range(0..ps.len())];
        let at = [rng.random_range(0.30..0.62), rng.random_range(-0.30..0.30)];
        if placed
            .iter()
            .any(|p| (p[0] - at[0]).hypot(p[1] - at[1]) < 0.14)
        {
            continue;
        }
        let mut o = object(e, pose, at, mesh_dir);
        // Solids that overlap are no scene at all (the physics pushes them apart, and one can
        // fly off): a lying can or a long box reaches past 7 cm from its centre, so the
        // footprints must clear each other by a centimetre too.
        let foot = o.footprint(Path::new("."))?;
        if feet
            .iter()
            .any(|f: &primgrasp_synth::Footprint| f.overlaps(&foot, MIN_GAP_M))
        {
            continue;
        }
        feet.push(foot);
        placed.push(at);
        // Rendering and planning do not read the mass; the physics replay does.
        crate::evalgrasps::set_mass(&mut o, crate::evalgrasps::mass_kg(e.name));
        objects.push(o);
        names.push(crate::evalgrasps::view_title(
            e.name,
            pose.yaw_deg,
            pose.lying,
        ));
    }
    let mut spec = primgrasp_synth::SceneSpec {
        objects,
        ..Default::default()
    };
    spec.table.top_z = table_z;
    spec.camera.position[2] += table_z;
    spec.camera.look_at[2] += table_z;
    // Within TOML's integer range, so that a saved miss's scene file can carry it.
    let noise_seed: u64 = rng.random::<u64>() & i64::MAX as u64;
    let scan = primgrasp_synth::render(&spec, noise_seed)?;
    // A start the arm can be in: redrawn (up to 100 times) while the robot's links touch each
    // other (a folded Home moved by 0.6 rad often does); the table and objects are the plan's
    // business, as a real start next to them would be.
    let home = robot.named("Home")?;
    let collider = primgrasp_world::RobotCollider::new(robot);
    let empty = primgrasp_world::World::default();
    let mut poses = Vec::new();
    let mut start = home.clone();
    let turn = rng.random_bool(0.35);
    for _ in 0..100 {
        start = home.clone();
        for (j, q) in start.iter_mut().enumerate() {
            *q += rng.random_range(-0.6..0.6);
            if !robot.arm.continuous.get(j).copied().unwrap_or(false) {
                *q = q.clamp(robot.arm.lower[j], robot.arm.upper[j]);
            }
        }
        robot.tree.link_poses(&start, &mut poses);
        if collider
            .first_contact(&poses, &empty, &|_, _| false)
            .is_none()
        {
            break;
        }
    }
    if turn {
        for (j, q) in start.iter_mut().enumerate() {
            if robot.arm.continuous.get(j).copied().unwrap_or(false) {
                *q += if rng.random_bool(0.5) {
                    std::f64::consts::TAU
                } else {
                    -std::f64::consts::TAU
                };
            }
        }
    }
    let input = PickInput {
        cloud: scan.cloud,
        camera: scan.base_from_camera,
        robot: robot.clone(),
        gripper: crate::pipeline::load_gripper(None)?,
        start,
        target: None,
        params: primgrasp_plan::PickParams::default(),
        seed: seed % 1000,
        name: format!("soak scene (seed {seed})"),
        grasp_source: GraspSource::Detected,
        clearance: primgrasp_plan::DEFAULT_CLEARANCE_M,
    };
    Ok(SoakDraw {
        setup: SimSetup { spec, input },
        names,
        table_z,
        turned: turn,
        noise_seed,
    })
}

/// What a soak runs.
#[derive(Debug, Clone, PartialEq)]
pub struct SoakParams {
    /// Scenes.
    pub scenes: usize,
    /// The first scene's seed (scene k uses seed + k).
    pub seed: u64,
    /// The validator's safety margin, m.
    pub margin_m: f64,
    /// The planner's clearance, m ([`PickInput::clearance`]).
    pub clearance_m: f64,
    /// Replay every plan in the physics simulator with these settings (None: validate only).
    pub simulate: Option<SimParams>,
    /// Write every simulated plan that is not held into this folder: its ground truth, a pick
    /// scene file that plans it again as the soak did, and the plan (`primgrasp simulate
    /// DIR/soak-S.toml DIR/soak-S.plan.json` replays it).
    pub save_misses: Option<std::path::PathBuf>,
}

impl Default for SoakParams {
    fn default() -> Self {
        SoakParams {
            scenes: 50,
            seed: 1,
            margin_m: crate::validate::DEFAULT_MARGIN_M,
            clearance_m: primgrasp_plan::DEFAULT_CLEARANCE_M,
            simulate: None,
            save_misses: None,
        }
    }
}

/// Runs `p.scenes` random scenes from `p.seed` on every core (each scene has its own seeds, and
/// each replay its own rapier world, so the results do not depend on the number of threads).
pub fn run(
    robot: &Robot,
    p: &SoakParams,
    mesh_dir: &Path,
    progress: impl Fn() + Sync,
) -> anyhow::Result<Vec<SoakScene>> {
    use rayon::prelude::*;
    let mut entries = catalogue();
    entries.extend(mesh_catalogue(mesh_dir));
    let margin_m = p.margin_m;
    let hulls = match p.simulate {
        Some(_) => Some(LinkHulls::load(robot).map_err(|e| anyhow::anyhow!("{e}"))?),
        None => None,
    };
    let cache = std::sync::Mutex::new(ShapeCache::default());
    (0..p.scenes)
        .into_par_iter()
        .map(|index| {
            let s = p.seed.wrapping_add(index as u64);
            let mut draw = scene_input(robot, &entries, mesh_dir, s)?;
            draw.setup.input.clearance = p.clearance_m;
            let input = &draw.setup.input;
            let mut sim = None;
            let outcome = match run_pick(input, true) {
                Ok(out) => match &out.plan {
                    Some(plan) => {
                        if let (Some(params), Some(hulls)) = (&p.simulate, &hulls) {
                            let r = replay(&draw, plan, hulls, params, &cache)?;
                            if let (Some(dir), false) = (&p.save_misses, r.outcome == Outcome::Held)
                            {
                                let what = format!(
                                    "{} of {}: {}: {}",
                                    r.label,
                                    r.target,
                                    r.outcome.name(),
                                    r.detail
                                );
                                save_miss(dir, s, &draw, Some(plan), &what)?;
                            }
                            sim = Some(r);
                        }
                        let r = crate::validate::validate_plan(input, &out.scene, plan, margin_m)?;
                        match r.problems.first() {
                            None => SoakOutcome::Valid {
                                clearance_m: r.guaranteed_clearance_m.unwrap_or(f64::INFINITY),
                            },
                            Some(p) => SoakOutcome::Invalid {
                                problem: p.clone(),
                                min_clearance_m: r
                                    .min_clearance
                                    .as_ref()
                                    .map_or(f64::NAN, |c| c.distance_m),
                            },
                        }
                    }
                    None => match out.attempts.last() {
                        Some(a) => SoakOutcome::NotPlanned {
                            cause: a.outcome.code().to_string(),
                            detail: a.outcome.to_string(),
                        },
                        None => SoakOutcome::NotPlanned {
                            cause: "no_grasp".into(),
                            detail: "no object with a grasp was detected".into(),
                        },
                    },
                },
                Err(e) => SoakOutcome::NotPlanned {
                    cause: "error".into(),
                    detail: format!("{e:#}"),
                },
            };
            // A scene with no plan is a miss too, with --simulate: its ground truth and pick
            // scene file, to plan it again.
            if let (Some(dir), Some(_), SoakOutcome::NotPlanned { cause, detail }) =
                (&p.save_misses, &p.simulate, &outcome)
            {
                save_miss(
                    dir,
                    s,
                    &draw,
                    None,
                    &format!("not planned: {cause}: {detail}"),
                )?;
            }
            progress();
            Ok(SoakScene {
                index,
                seed: s,
                objects: draw.names,
                table_z: draw.table_z,
                start: draw.setup.input.start.clone(),
                turned: draw.turned,
                outcome,
                sim,
            })
        })
        .collect()
}

/// Writes soak scene `seed`'s miss into `dir`: `soak-SEED.scene.toml` (the ground truth),
/// `soak-SEED.toml` (a pick scene file with the soak's start, noise and planner seeds, which
/// plans it again) and, when it was planned, `soak-SEED.plan.json`.
fn save_miss(
    dir: &Path,
    seed: u64,
    draw: &SoakDraw,
    plan: Option<&primgrasp_plan::Plan>,
    what: &str,
) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--save-misses {}: cannot create the folder", dir.display()))?;
    let stem = format!("soak-{seed}");
    let truth = dir.join(format!("{stem}.scene.toml"));
    let scene = dir.join(format!("{stem}.toml"));
    let plan_path = dir.join(format!("{stem}.plan.json"));
    let replay = match plan {
        Some(_) => format!(
            "# replay: primgrasp simulate {} {}\n",
            scene.display(),
            plan_path.display()
        ),
        None => String::new(),
    };
    let header = format!(
        "# eval soak, scene seed {seed} ({}): {what}\n{replay}",
        draw.names.join(", "),
    );
    crate::evalgrasps::write_truth(&draw.setup.spec, &truth, &header)?;
    let input = &draw.setup.input;
    crate::evalgrasps::write_pick_scene(
        &scene,
        &format!(
            "{header}# plan it again as the soak did: primgrasp pick {}\n",
            scene.display()
        ),
        &input.start,
        &format!("{stem}.scene.toml"),
        draw.noise_seed,
        input.seed,
    )?;
    if let Some(plan) = plan {
        let json = crate::pickcmd::plan_json(&input.robot, plan, false);
        primgrasp_cloud::io::write_atomic(
            &plan_path,
            serde_json::to_string_pretty(&json)?.as_bytes(),
        )?;
    }
    Ok(())
}

/// Replays a soak plan on the scene's ground truth.
fn replay(
    draw: &SoakDraw,
    plan: &primgrasp_plan::Plan,
    hulls: &LinkHulls,
    params: &SimParams,
    cache: &std::sync::Mutex<ShapeCache>,
) -> anyhow::Result<SoakSim> {
    let scene = SimScene::new(
        &draw.setup.spec,
        &mut cache.lock().unwrap_or_else(|e| e.into_inner()),
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", draw.setup.input.name))?;
    let r = crate::simcmd::simulate(
        &draw.setup,
        &scene,
        hulls,
        &SimPlan::from_plan(plan),
        params,
        "the plan",
    )?;
    Ok(SoakSim {
        outcome: r.outcome,
        detail: r.detail,
        label: plan.grasp.label.to_string(),
        target: draw.names.get(r.target).cloned().unwrap_or_default(),
        lift_height_m: r.lift_height_m,
        max_other_displacement_m: r.max_other_displacement_m,
        mu_required: plan.executed_mu_required,
    })
}

/// Held of planned, in bands of the friction the executed grasp needs (`mu_required`): one
/// line, the bands with no plan left out.
fn held_by_need(simulated: &[&SoakScene]) -> String {
    const BANDS: [(f64, f64, &str); 4] = [
        (f64::NEG_INFINITY, 0.3, "μ ≤ 0.3"),
        (0.3, 0.45, "0.3-0.45"),
        (0.45, 0.6, "0.45-0.6"),
        (0.6, f64::INFINITY, "> 0.6"),
    ];
    let mut parts = Vec::new();
    for (lo, hi, name) in BANDS {
        let inside: Vec<&SoakSim> = simulated
            .iter()
            .filter_map(|s| s.sim.as_ref())
            .filter(|r| r.mu_required > lo && r.mu_required <= hi)
            .collect();
        if !inside.is_empty() {
            let held = inside.iter().filter(|r| r.outcome == Outcome::Held).count();
            parts.push(format!("{name}: {held} / {}", inside.len()));
        }
    }
    let unscored = simulated
        .iter()
        .filter_map(|s| s.sim.as_ref())
        .filter(|r| r.mu_required.is_nan())
        .count();
    if unscored > 0 {
        parts.push(format!("unscored: {unscored}"));
    }
    format!(
        "held by the friction the executed grasp needs (its score): {}",
        parts.join("; ")
    )
}

/// The soak's table: scenes, planned, invalid, and each cause of no plan.
pub fn table(scenes: &[SoakScene]) -> String {
    use std::fmt::Write;
    let valid = scenes
        .iter()
        .filter(|s| matches!(s.outcome, SoakOutcome::Valid { .. }))
        .count();
    let invalid: Vec<&SoakScene> = scenes
        .iter()
        .filter(|s| matches!(s.outcome, SoakOutcome::Invalid { .. }))
        .collect();
    let mut causes: BTreeMap<&str, usize> = BTreeMap::new();
    for s in scenes {
        if let SoakOutcome::NotPlanned { cause, .. } = &s.outcome {
            *causes.entry(cause.as_str()).or_default() += 1;
        }
    }
    let turned = scenes.iter().filter(|s| s.turned).count();
    let clearance = {
        let mut c: Vec<f64> = scenes
            .iter()
            .filter_map(|s| match s.outcome {
                SoakOutcome::Valid { clearance_m } => Some(clearance_m),
                _ => None,
            })
            .collect();
        c.sort_by(f64::total_cmp);
        c.first().copied()
    };
    let mut out = String::new();
    let _ = writeln!(out, "| scenes | planned | valid | invalid | not planned |");
    let _ = writeln!(out, "|---:|---:|---:|---:|---:|");
    let _ = writeln!(
        out,
        "| {} | {} | {valid} | **{}** | {} |",
        scenes.len(),
        valid + invalid.len(),
        invalid.len(),
        scenes.len() - valid - invalid.len()
    );
    let _ = writeln!(
        out,
        "not planned, by the last grasp's outcome: {}",
        if causes.is_empty() {
            "none".to_string()
        } else {
            causes
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    let _ = writeln!(
        out,
        "{turned} scenes start with the continuous joints a whole turn from Home's readings (Home's joint 1 is already 4.80 rad, past π); least guaranteed clearance of a valid plan: {}",
        clearance.map_or("-".to_string(), |c| format!("{:.1} mm", c * 1e3))
    );
    let simulated: Vec<&SoakScene> = scenes.iter().filter(|s| s.sim.is_some()).collect();
    if !simulated.is_empty() {
        let count = |o: Outcome| {
            simulated
                .iter()
                .filter(|s| s.sim.as_ref().is_some_and(|r| r.outcome == o))
                .count()
        };
        let held = count(Outcome::Held);
        let causes: Vec<String> = Outcome::ALL[1..]
            .iter()
            .filter(|&&o| count(o) > 0)
            .map(|&o| format!("{} {}", o.name(), count(o)))
            .collect();
        let _ = writeln!(
            out,
            "simulated: **{held} of {} planned held ({:.1} %)**; {}",
            simulated.len(),
            100.0 * held as f64 / simulated.len() as f64,
            if causes.is_empty() {
                "no misses".to_string()
            } else {
                causes.join(", ")
            }
        );
        // How the friction score's verdict bears out: held of planned, by what the executed
        // grasp needs against the replay's μ.
        let _ = writeln!(out, "{}", held_by_need(&simulated));
        for s in &simulated {
            if let Some(r) = s.sim.as_ref().filter(|r| r.outcome != Outcome::Held) {
                let _ = writeln!(
                    out,
                    "not held: scene {} (seed {}; {}): {} of {}: {}: {} (the grasp needs μ {:.2})",
                    s.index,
                    s.seed,
                    s.objects.join(", "),
                    r.label,
                    r.target,
                    r.outcome.name(),
                    r.detail,
                    r.mu_required
                );
            }
        }
    }
    for s in invalid {
        if let SoakOutcome::Invalid {
            problem,
            min_clearance_m,
        } = &s.outcome
        {
            let _ = writeln!(
                out,
                "invalid: scene {} ({}): {problem}; least clearance at a sample {:.1} mm",
                s.index,
                s.objects.join(", "),
                min_clearance_m * 1e3
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(mu: f64, outcome: Outcome) -> SoakScene {
        SoakScene {
            index: 0,
            seed: 1,
            objects: vec!["Soup can".into()],
            table_z: 0.0,
            start: vec![0.0; 6],
            turned: false,
            outcome: SoakOutcome::Valid { clearance_m: 0.01 },
            sim: Some(SoakSim {
                outcome,
                detail: String::new(),
                label: "top".into(),
                target: "Soup can".into(),
                lift_height_m: 0.1,
                max_other_displacement_m: 0.0,
                mu_required: mu,
            }),
        }
    }

    #[test]
    fn the_held_table_bands_plans_by_the_friction_they_need() {
        use Outcome::{Held, Slipped};
        let all = [
            scene(0.05, Held),
            scene(0.3, Slipped), // a band's upper bound is inside it
            scene(0.31, Held),
            scene(0.5, Held),
            scene(0.6, Slipped),
            scene(f64::INFINITY, Slipped),
            scene(1.2, Held),
            scene(f64::NAN, Held),
        ];
        let refs: Vec<&SoakScene> = all.iter().collect();
        assert_eq!(
            held_by_need(&refs),
            "held by the friction the executed grasp needs (its score): μ ≤ 0.3: 1 / 2; \
             0.3-0.45: 1 / 1; 0.45-0.6: 1 / 2; > 0.6: 1 / 2; unscored: 1"
        );
        // Bands with no plan are left out.
        let refs: Vec<&SoakScene> = all[..2].iter().collect();
        assert_eq!(
            held_by_need(&refs),
            "held by the friction the executed grasp needs (its score): μ ≤ 0.3: 1 / 2"
        );
    }
}
