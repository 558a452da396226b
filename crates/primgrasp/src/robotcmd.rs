//! `primgrasp ik` and `primgrasp feasible`.

use crate::report::{FeasibilityJson, RobotJson, SegmentJson};
use anyhow::{bail, Context, Result};
use primgrasp_cloud::frames::pose_from_xyz_xyzw;
use primgrasp_plan::{scene_world, Checker, FeasibilityParams, Verdict};
use primgrasp_robot::{IkOptions, IkSolver, Robot};
use serde::Serialize;
use std::path::Path;
use std::time::{Duration, Instant};

/// The robot of `--robot DIR`; without it `robots/mico` in the working directory, else the
/// built-in MICO.
pub fn load_robot(dir: Option<&Path>) -> Result<Robot> {
    let default = Path::new("robots/mico");
    Ok(match dir {
        Some(d) => Robot::load(d)?,
        None if default.join("robot.toml").is_file() => Robot::load(default)?,
        None => Robot::builtin_mico()?,
    })
}

/// `ik --json` output.
#[derive(Debug, Serialize)]
pub struct IkJson {
    /// The tool link solved for.
    pub tip_link: String,
    /// Planning joints, URDF order.
    pub joint_names: Vec<String>,
    /// One entry per pose: the configuration (rad), or null.
    pub solutions: Vec<Option<Vec<f64>>>,
    /// Solve time per pose, ms.
    pub timings_ms: Vec<f64>,
    /// With `--count N` > 1: up to N distinct solutions per pose.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub all_solutions: Option<Vec<Vec<Vec<f64>>>>,
}

/// Reads a JSON array of `[x, y, z, qx, qy, qz, qw]` poses.
pub fn read_poses(path: &Path) -> Result<Vec<nalgebra::Isometry3<f64>>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the poses file", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: not JSON: {e}", path.display()))?;
    let arr = v.as_array().with_context(|| {
        format!(
            "{}: expected a JSON array of [x, y, z, qx, qy, qz, qw] poses",
            path.display()
        )
    })?;
    let mut out = Vec::with_capacity(arr.len());
    for (i, e) in arr.iter().enumerate() {
        let what = format!("{}[{i}]", path.display());
        let nums: Option<Vec<f64>> = e
            .as_array()
            .map(|a| {
                a.iter()
                    .map(serde_json::Value::as_f64)
                    .collect::<Option<Vec<_>>>()
            })
            .unwrap_or(None);
        let nums = match nums {
            Some(n) if n.len() == 7 => n,
            _ => bail!("{what}: expected [x, y, z, qx, qy, qz, qw] (7 numbers; m, quaternion x y z w), got {e}"),
        };
        let (p, warn) = pose_from_xyz_xyzw(
            &what,
            [nums[0], nums[1], nums[2]],
            [nums[3], nums[4], nums[5], nums[6]],
        )?;
        if let Some(w) = warn {
            eprintln!("warning: {w}");
        }
        out.push(p);
    }
    Ok(out)
}

/// Runs `ik`.
#[allow(clippy::too_many_arguments)]
pub fn run_ik(
    pose: Option<&str>,
    poses: Option<&Path>,
    robot: Option<&Path>,
    json: bool,
    count: usize,
    budget_ms: f64,
    seed: u64,
) -> Result<()> {
    let robot = load_robot(robot)?;
    let targets = match (pose, poses) {
        (Some(_), Some(_)) => bail!("give either --pose or --poses, not both"),
        (Some(p), None) => {
            let (p, warn) = primgrasp_cloud::frames::parse_pose("--pose", p)?;
            if let Some(w) = warn {
                eprintln!("warning: {w}");
            }
            vec![p]
        }
        (None, Some(f)) => read_poses(f)?,
        (None, None) => bail!("give the tool pose: --pose x,y,z,qx,qy,qz,qw or --poses FILE.json"),
    };
    if !(budget_ms.is_finite() && budget_ms > 0.0) {
        bail!("--budget-ms = {budget_ms}: need a positive number of milliseconds");
    }
    if count == 0 {
        bail!("--count must be at least 1");
    }
    let mut ik = IkSolver::new(
        &robot.arm,
        IkOptions {
            budget: Duration::from_secs_f64(budget_ms / 1e3),
            seed,
            ..IkOptions::default()
        },
    );
    let mid = robot.arm.mid();
    let mut out = IkJson {
        tip_link: robot.tip_link().to_string(),
        joint_names: robot.joint_names.clone(),
        solutions: Vec::new(),
        timings_ms: Vec::new(),
        all_solutions: (count > 1).then(Vec::new),
    };
    for t in &targets {
        let s = Instant::now();
        ik.reseed(seed);
        if count > 1 {
            let all = ik.solve_many(t, &mid, count, 0.1);
            out.solutions.push(all.first().cloned());
            if let Some(a) = out.all_solutions.as_mut() {
                a.push(all);
            }
        } else {
            out.solutions.push(ik.solve(t, &mid).ok());
        }
        out.timings_ms.push(s.elapsed().as_secs_f64() * 1e3);
    }
    if json {
        println!("{}", serde_json::to_string(&out)?);
    } else {
        println!(
            "{} → {}: {}",
            robot.config.robot.base_link,
            out.tip_link,
            out.joint_names.join(" ")
        );
        for (i, (s, ms)) in out.solutions.iter().zip(&out.timings_ms).enumerate() {
            match s {
                Some(q) => println!(
                    "pose {i}: q = [{}] rad ({ms:.3} ms)",
                    q.iter().map(|v| format!("{v:.5}")).collect::<Vec<_>>().join(", ")
                ),
                None => println!("pose {i}: no solution within {budget_ms} ms (out of reach, or at the workspace edge)"),
            }
        }
    }
    if out.solutions.iter().all(Option::is_none) {
        bail!("no pose had an IK solution within --budget-ms {budget_ms}");
    }
    Ok(())
}

/// Arguments of `feasible` beyond the cloud and the detection settings.
#[derive(Debug, Clone, Copy)]
pub struct FeasibleOptions {
    /// Budget per grasp, ms.
    pub budget_ms: f64,
    /// Pre-grasp offset, m.
    pub pregrasp: f64,
    /// Seed.
    pub seed: u64,
}

impl FeasibleOptions {
    /// A positive budget and a pre-grasp offset in [0, 1) m.
    pub fn check(&self) -> Result<()> {
        if !(self.budget_ms.is_finite() && self.budget_ms > 0.0) {
            bail!(
                "--budget-ms = {}: need a positive number of milliseconds",
                self.budget_ms
            );
        }
        if !(self.pregrasp.is_finite() && (0.0..1.0).contains(&self.pregrasp)) {
            bail!(
                "--pregrasp = {}: need a distance in metres in [0, 1)",
                self.pregrasp
            );
        }
        Ok(())
    }
}

/// Every grasp's feasibility verdict, per object in order: the collision world of `scene` (its
/// table and object hulls), IK within the budget, the pre-grasp. Returns the verdicts, the
/// robot's reach from its shoulder (m) and the time taken (ms); `name` names the cloud in
/// messages.
pub fn feasibility(
    cloud: &primgrasp_cloud::Cloud,
    scene: &primgrasp_segment::TableScene,
    det: &[crate::report::Detection],
    robot: &Robot,
    gripper: primgrasp_grasp::Gripper,
    opts: &FeasibleOptions,
    name: &str,
) -> Result<(Vec<Vec<Verdict>>, f64, f64)> {
    opts.check()?;
    let params = FeasibilityParams {
        pregrasp: opts.pregrasp,
        budget: Duration::from_secs_f64(opts.budget_ms / 1e3),
        seed: opts.seed,
        ..FeasibilityParams::default()
    };
    let world = scene_world(cloud, scene, params.table_thickness)
        .map_err(|e| anyhow::anyhow!("{name}: collision world: {e}"))?;
    let checker = Checker::new(robot, world, gripper, params);
    let tf = Instant::now();
    let mut verdicts = Vec::new();
    for (o, d) in scene.objects.iter().zip(det) {
        let mut v = Vec::new();
        if let Ok((s, grasps)) = d {
            for (k, g) in grasps.iter().enumerate() {
                v.push(checker.check(o.id, g, s, k as u64));
            }
        }
        verdicts.push(v);
    }
    Ok((verdicts, checker.reach, tf.elapsed().as_secs_f64() * 1e3))
}

/// `feasible --json`: `detect --json` with every grasp's verdict, the robot, and the stage times.
pub fn feasible_json(
    scene: &primgrasp_segment::TableScene,
    det: &[crate::report::Detection],
    verdicts: &[Vec<Verdict>],
    robot: &Robot,
    load_ms: f64,
    detect_ms: f64,
    feasible_ms: f64,
) -> SegmentJson {
    let mut j = SegmentJson::new(scene, false, load_ms).with_detections(det);
    for (o, v) in j.objects.iter_mut().zip(verdicts) {
        if let Some(gs) = o.grasps.as_mut() {
            for (g, verdict) in gs.iter_mut().zip(v) {
                g.feasibility = Some(FeasibilityJson::new(verdict));
            }
        }
    }
    j.robot = Some(RobotJson {
        tip_link: robot.tip_link().to_string(),
        joint_names: robot.joint_names.clone(),
    });
    j.timings_ms.insert(
        "detection".into(),
        serde_json::json!((detect_ms * 1000.0).round() / 1000.0),
    );
    j.timings_ms.insert(
        "feasibility".into(),
        serde_json::json!((feasible_ms * 1000.0).round() / 1000.0),
    );
    j
}

/// Runs `feasible`.
#[allow(clippy::too_many_arguments)]
pub fn run_feasible(
    cloud_path: &Path,
    intrinsics: Option<&str>,
    depth_scale: f64,
    pick: crate::input::Pick<'_>,
    camera: Option<&str>,
    seg: &primgrasp_segment::SegmentParams,
    shape: &primgrasp_shape::classify::ShapeParams,
    robot_dir: Option<&Path>,
    json: bool,
    opts: FeasibleOptions,
    viz: &crate::pictures::VizArgs,
    quiet: bool,
) -> Result<()> {
    opts.check()?;
    let robot = load_robot(robot_dir)?;
    let gripper = crate::pipeline::load_gripper(robot_dir)?;
    let t = Instant::now();
    let (cloud, pose) = crate::input::load_cloud_and_pose(
        cloud_path,
        intrinsics,
        depth_scale,
        pick,
        camera,
        robot_dir,
    )?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let (scene, det, detect_ms) =
        crate::pipeline::detect(&cloud, pose.as_ref(), seg, shape, &gripper)
            .with_context(|| cloud_path.display().to_string())?;
    let (verdicts, reach, feasible_ms) = feasibility(
        &cloud,
        &scene,
        &det,
        &robot,
        gripper,
        &opts,
        &cloud_path.display().to_string(),
    )?;
    if viz.wanted() {
        let n_ok = verdicts
            .iter()
            .flatten()
            .filter(|v| v.is_feasible())
            .count();
        let n_all = verdicts.iter().map(Vec::len).sum::<usize>();
        let mut d = crate::pictures::scene_drawing(
            &format!(
                "feasible {}: {n_ok} of {n_all} grasps feasible",
                cloud_path.display()
            ),
            &cloud,
            &scene,
        );
        crate::pictures::add_detections(
            &mut d,
            &scene,
            &det,
            &gripper,
            &crate::pictures::GraspStyle::Verdicts(&verdicts),
        );
        viz.write(&d, quiet || json)?;
    }
    if json {
        let j = feasible_json(
            &scene,
            &det,
            &verdicts,
            &robot,
            load_ms,
            detect_ms,
            feasible_ms,
        );
        println!("{}", serde_json::to_string(&j)?);
        return Ok(());
    }
    println!(
        "{}: {} objects; reach {:.3} m from the shoulder; pre-grasp {:.2} m",
        cloud_path.display(),
        scene.objects.len(),
        reach,
        opts.pregrasp
    );
    for ((o, d), v) in scene.objects.iter().zip(&det).zip(&verdicts) {
        match d {
            Ok((s, grasps)) => {
                println!("  object {}: {}", o.id, s.kind.name());
                for (g, verdict) in grasps.iter().zip(v) {
                    match verdict {
                        Verdict::Feasible { q, ms, .. } => println!(
                            "    {:5} {:22} feasible   q = [{}] ({ms:.1} ms)",
                            g.kind.name(),
                            g.label,
                            q.iter()
                                .map(|x| format!("{x:.3}"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                        Verdict::Rejected {
                            reason, detail, ms, ..
                        } => println!(
                            "    {:5} {:22} rejected   {}: {detail} ({ms:.1} ms)",
                            g.kind.name(),
                            g.label,
                            reason.code()
                        ),
                    }
                }
            }
            Err(e) => println!("  object {}: {e}", o.id),
        }
    }
    println!("feasibility: {feasible_ms:.1} ms");
    Ok(())
}
