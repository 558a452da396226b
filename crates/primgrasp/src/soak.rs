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

use crate::eval::{catalogue, mesh_catalogue, object, poses, Entry};
use crate::pickcmd::{run_pick, GraspSource, PickInput};
use primgrasp_robot::Robot;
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
}

/// Soak scene `seed` (what [`run`] plans as scene `seed - run's seed`): its pick input, the
/// objects' names, the table height and whether the start was turned a whole turn.
pub fn scene(
    robot: &Robot,
    mesh_dir: &Path,
    seed: u64,
) -> anyhow::Result<(PickInput, Vec<String>, f64, bool)> {
    let mut entries = catalogue();
    entries.extend(mesh_catalogue(mesh_dir));
    scene_input(robot, &entries, mesh_dir, seed)
}

fn scene_input(
    robot: &Robot,
    entries: &[Entry],
    mesh_dir: &Path,
    seed: u64,
) -> anyhow::Result<(PickInput, Vec<String>, f64, bool)> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let n = rng.random_range(1..=4usize);
    let table_z = -rng.random_range(0.0..0.08);
    let mut objects = Vec::new();
    let mut names = Vec::new();
    let mut placed: Vec<[f64; 2]> = Vec::new();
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
        placed.push(at);
        objects.push(object(e, pose, at, mesh_dir));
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
    let scan = primgrasp_synth::render(&spec, rng.random())?;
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
    Ok((input, names, table_z, turn))
}

/// What a soak runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoakParams {
    /// Scenes.
    pub scenes: usize,
    /// The first scene's seed (scene k uses seed + k).
    pub seed: u64,
    /// The validator's safety margin, m.
    pub margin_m: f64,
    /// The planner's clearance, m ([`PickInput::clearance`]).
    pub clearance_m: f64,
}

impl Default for SoakParams {
    fn default() -> Self {
        SoakParams {
            scenes: 50,
            seed: 1,
            margin_m: crate::validate::DEFAULT_MARGIN_M,
            clearance_m: primgrasp_plan::DEFAULT_CLEARANCE_M,
        }
    }
}

/// Runs `p.scenes` random scenes from `p.seed` on every core (each scene has its own seeds, so
/// the results do not depend on the number of threads).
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
    (0..p.scenes)
        .into_par_iter()
        .map(|index| {
            let s = p.seed.wrapping_add(index as u64);
            let (mut input, objects, table_z, turned) = scene_input(robot, &entries, mesh_dir, s)?;
            input.clearance = p.clearance_m;
            let outcome = match run_pick(&input, true) {
                Ok(out) => match &out.plan {
                    Some(plan) => {
                        let r = crate::validate::validate_plan(&input, &out.scene, plan, margin_m)?;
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
            progress();
            Ok(SoakScene {
                index,
                objects,
                table_z,
                start: input.start.clone(),
                turned,
                outcome,
            })
        })
        .collect()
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
