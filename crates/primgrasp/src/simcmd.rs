//! `primgrasp simulate`: replay a pick plan in physics (crates/sim) on a scene file's ground
//! truth, and the pieces `eval grasps` shares with it.

use crate::pickcmd::{run_pick, GraspSource, PickInput};
use anyhow::{bail, Context, Result};
use nalgebra::Point3;
use primgrasp_plan::Plan;
use primgrasp_robot::Robot;
use primgrasp_sim::{LinkHulls, ShapeCache, SimParams, SimReport, SimScene, Trajectory};
use primgrasp_synth::SceneSpec;
use serde::Serialize;
use std::path::Path;

/// A scene with ground truth, and the pick input planned on its synthetic scan.
pub struct SimSetup {
    /// The ground truth.
    pub spec: SceneSpec,
    /// The pick input (the scan, robot, gripper, start, planner settings).
    pub input: PickInput,
}

/// Reads a scene file for simulation: a pick scene whose `[cloud]` is `synth = …`, or a
/// synthetic scene (`scenes/*.toml`), planned from Home with the default robot.
pub fn sim_setup(path: &Path, seed: Option<u64>) -> Result<SimSetup> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the scene", path.display()))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| {
        let e = crate::pickcmd::toml_error(&text, &e);
        anyhow::anyhow!("{}: not a TOML scene file: {e}", path.display())
    })?;
    if table.contains_key("objects") {
        let base = path.parent().unwrap_or(Path::new("."));
        let spec = SceneSpec::from_toml(&text, &path.display().to_string(), base)?;
        let seed = seed.unwrap_or(0);
        let scan = primgrasp_synth::render(&spec, seed)?;
        let robot = crate::robotcmd::load_robot(None)?;
        let gripper = crate::pipeline::load_gripper(None)?;
        let start = robot.named("Home")?;
        let input = PickInput {
            cloud: scan.cloud,
            camera: scan.base_from_camera,
            robot,
            gripper,
            start,
            target: None,
            params: primgrasp_plan::PickParams::default(),
            seed,
            name: path.display().to_string(),
            grasp_source: GraspSource::Detected,
            clearance: primgrasp_plan::DEFAULT_CLEARANCE_M,
        };
        return Ok(SimSetup { spec, input });
    }
    let (input, scene) = crate::pickcmd::scene_input(path, seed)?;
    let Some(synth) = &scene.cloud.synth else {
        bail!(
            "{}: [cloud] is a recorded cloud, which has no ground truth to simulate; simulate \
             needs a synthetic scene ([cloud] synth = \"scene.toml\")",
            path.display()
        );
    };
    let synth_path = path.parent().unwrap_or(Path::new(".")).join(synth);
    let spec = SceneSpec::read(&synth_path)?;
    if scene.robot.base_pose.is_some() {
        bail!(
            "{}: robot.base_pose: simulate takes the robot base as the scene's frame; \
             remove base_pose",
            path.display()
        );
    }
    Ok(SimSetup { spec, input })
}

/// What the simulator needs of a plan.
#[derive(Debug, Clone)]
pub struct SimPlan {
    /// Positions, rad.
    pub points: Vec<Vec<f64>>,
    /// Sample period, s.
    pub dt: f64,
    /// The close command, s.
    pub close_time_s: f64,
    /// Where the fingertips close (g'_p), base frame.
    pub g_p_prime: Point3<f64>,
    /// The grasp's label.
    pub label: String,
    /// The close duration the plan allows, s.
    pub close_duration_s: f64,
    /// Planned here for this scene (not read from a file): its grasp is simulated even when
    /// it lies far from every object (the fingers then close on air: `missed`).
    pub planned_here: bool,
}

impl SimPlan {
    /// From a plan `pick` just made.
    pub fn from_plan(p: &Plan) -> Self {
        SimPlan {
            points: p.points.clone(),
            dt: p.dt,
            close_time_s: p.grasp_index as f64 * p.dt,
            g_p_prime: p.grasp.g_p_prime,
            label: p.grasp.label.to_string(),
            close_duration_s: p.close_duration_s,
            planned_here: true,
        }
    }

    /// From a plan.json file, checked against `robot`.
    pub fn read(path: &Path, robot: &Robot) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the plan", path.display()))?;
        let f = crate::pickcmd::parse_plan(&text, path, robot)?;
        let close = f
            .json
            .gripper
            .iter()
            .find(|g| g.command == "close")
            .with_context(|| format!("{}: gripper: no \"close\" command", path.display()))?;
        let close_time_s = close.time_from_start;
        if !(close_time_s.is_finite() && close_time_s >= 0.0) {
            bail!(
                "{}: gripper close: time_from_start = {close_time_s}: expected seconds >= 0",
                path.display()
            );
        }
        let xyz = f.json.grasp.g_p_prime;
        if xyz.iter().any(|x| !x.is_finite()) {
            bail!("{}: grasp.g_p_prime: expected [x, y, z]", path.display());
        }
        Ok(SimPlan {
            close_time_s,
            g_p_prime: Point3::new(xyz[0], xyz[1], xyz[2]),
            label: f.json.grasp.label.to_string(),
            close_duration_s: close.close_duration_s.unwrap_or(f64::NAN),
            points: f.points,
            dt: f.dt,
            planned_here: false,
        })
    }
}

/// The simulator's settings for `input`'s gripper, with these overrides.
pub fn sim_params(input: &PickInput, friction: f64, mass_scale: f64) -> Result<SimParams> {
    let p = SimParams {
        friction,
        mass_scale,
        finger_torque_nm: input.gripper.finger_torque,
        finger_speed_rad_s: input.gripper.finger_speed,
        ..SimParams::default()
    };
    p.check().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(p)
}

/// Simulates `plan` in `setup`'s ground truth: checks that the plan belongs to the scene (it
/// starts at the scene's start, and its grasp lies on one of the scene's objects).
pub fn simulate(
    setup: &SimSetup,
    scene: &SimScene,
    hulls: &LinkHulls,
    plan: &SimPlan,
    params: &SimParams,
    plan_name: &str,
) -> Result<SimReport> {
    let start = &setup.input.start;
    if let Some(p) = plan.points.first() {
        if let Some(j) = (0..p.len().min(start.len())).find(|&j| (p[j] - start[j]).abs() > 1e-3) {
            bail!(
                "{plan_name}: points[0].positions[{j}] = {:.4} rad, but {} starts at {:.4}: the plan is for another scene or start",
                p[j],
                setup.input.name,
                start[j]
            );
        }
    }
    let Some((target, d)) = scene.nearest(&plan.g_p_prime) else {
        bail!("{}: no objects to simulate", setup.input.name);
    };
    if d > 0.03 && !plan.planned_here {
        let g = plan.g_p_prime;
        bail!(
            "{plan_name}: grasp.g_p_prime ({:.3}, {:.3}, {:.3}) is {:.0} mm from every object of {}: the plan is for another scene",
            g.x,
            g.y,
            g.z,
            d * 1e3,
            setup.input.name
        );
    }
    let t = Trajectory {
        points: &plan.points,
        dt_s: plan.dt,
        close_time_s: plan.close_time_s,
    };
    primgrasp_sim::simulate(&setup.input.robot, hulls, scene, &t, target, params)
        .map_err(|e| anyhow::anyhow!("{plan_name}: {e}"))
}

/// Plans a pick on `setup` (detect → pick from its start) and simulates it. `Ok(None)` when
/// nothing could be planned.
pub fn plan_and_simulate(
    setup: &SimSetup,
    cache: &mut ShapeCache,
    hulls: &LinkHulls,
    params: &SimParams,
) -> Result<Option<(Plan, SimReport)>> {
    let out = run_pick(&setup.input, true)?;
    let Some(plan) = out.plan else {
        return Ok(None);
    };
    let scene = SimScene::new(&setup.spec, cache)?;
    let report = simulate(
        setup,
        &scene,
        hulls,
        &SimPlan::from_plan(&plan),
        params,
        "the plan",
    )?;
    Ok(Some((plan, report)))
}

/// `simulate --json`.
#[derive(Debug, Serialize)]
pub struct SimJson<'a> {
    /// The scene file.
    pub scene: String,
    /// The report (frames left out).
    #[serde(flatten)]
    pub report: &'a SimReport,
    /// The grasp's label.
    pub label: &'a str,
    /// The plan's close command and close duration, s.
    pub close_time_s: f64,
    /// How long the plan holds still for the close, s.
    pub close_duration_s: f64,
    /// The target's mass, kg.
    pub target_mass_kg: f64,
    /// The settings.
    pub params: &'a SimParams,
}

/// The header of [`trace_csv`]: positions in m, quaternions x y z w, angles in rad, the tilt
/// in degrees.
pub const TRACE_HEADER: &str = "t_s,finger_1_rad,finger_2_rad,\
tool_x,tool_y,tool_z,tool_qx,tool_qy,tool_qz,tool_qw,\
target_x,target_y,target_z,target_qx,target_qy,target_qz,target_qw,\
target_in_tool_x,target_in_tool_y,target_in_tool_z,target_tilt_deg";

/// The replay's frames as CSV ([`TRACE_HEADER`], one row per frame): the finger joints, the
/// tool (FK of the arm's joints) and the target body in the base frame, the target in the tool
/// frame (constant while the grasp holds it still; its drift is the slip), and the target's tilt
/// from its pose in the first frame.
pub fn trace_csv(robot: &Robot, report: &SimReport) -> String {
    use std::fmt::Write;
    let mut out = String::from(TRACE_HEADER);
    out.push('\n');
    let Some(first) = report.frames.first() else {
        return out;
    };
    let start = pose7(&first.objects[report.target]);
    let p = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.6}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    for f in &report.frames {
        let tool = robot.arm.fk(&f.q);
        let target = pose7(&f.objects[report.target]);
        let rel = tool.inverse() * target;
        let _ = writeln!(
            out,
            "{:.3},{:.6},{:.6},{},{},{},{:.3}",
            f.t_s,
            f.fingers[0],
            f.fingers[1],
            p(&primgrasp_sim::xyz_xyzw(&tool)),
            p(&f.objects[report.target]),
            p(rel.translation.vector.as_slice()),
            primgrasp_sim::tilt_deg(&start, &target)
        );
    }
    out
}

/// The target's simulated mass, kg.
pub fn target_mass(scene: &SimScene, target: usize, params: &SimParams) -> f64 {
    let o = &scene.objects[target];
    let m = match o.solid.mass {
        Some(m) => m,
        None => o.shape.mass_properties(o.solid.density).mass(),
    };
    m * params.mass_scale
}

/// The picture of a simulated pick: the ground-truth objects at their final poses (the target
/// in black), the robot at the end, and for the HTML view the whole replay, objects included.
pub fn sim_drawing(
    robot: &Robot,
    hulls: &LinkHulls,
    scene: &SimScene,
    report: &SimReport,
    title: &str,
) -> primgrasp_viz::Drawing {
    use primgrasp_viz::drawing::{Animation, Triangle};
    use primgrasp_viz::palette;
    let mut d = primgrasp_viz::Drawing::new(title);
    let object_tris: Vec<Vec<[Point3<f64>; 3]>> = scene
        .objects
        .iter()
        .map(|o| primgrasp_sim::triangles(&o.shape))
        .collect();
    let color = |i: usize| {
        if i == report.target {
            palette::PICKED
        } else {
            palette::object(i)
        }
    };
    let last = report.frames.last();
    for (i, tris) in object_tris.iter().enumerate() {
        let pose = last
            .map(|f| pose7(&f.objects[i]))
            .unwrap_or(scene.objects[i].solid.base_from_body);
        for t in tris {
            d.triangles.push(Triangle {
                p: t.map(|v| pose * v),
                color: color(i),
            });
        }
    }
    d.legend_entry(palette::PICKED, "target (ground truth)");
    let t = &scene.table;
    let (lo, hi) = (
        Point3::new(
            t.center[0] - t.size[0] / 2.0,
            t.center[1] - t.size[1] / 2.0,
            t.top_z,
        ),
        Point3::new(
            t.center[0] + t.size[0] / 2.0,
            t.center[1] + t.size[1] / 2.0,
            t.top_z,
        ),
    );
    for (a, b) in [
        (lo, Point3::new(hi.x, lo.y, lo.z)),
        (Point3::new(hi.x, lo.y, lo.z), hi),
        (hi, Point3::new(lo.x, hi.y, lo.z)),
        (Point3::new(lo.x, hi.y, lo.z), lo),
    ] {
        d.lines.push(primgrasp_viz::drawing::Line {
            a,
            b,
            color: palette::TABLE,
            width: 1,
        });
    }
    if let Some(f) = last {
        d.add_robot(robot, &f.q, palette::ROBOT_START);
        d.legend_entry(palette::ROBOT_START, "robot at the end");
    }
    // The replay: robot links (hulls where the robot has them) and objects.
    let n = robot.tree.links.len();
    let mut parts: Vec<(usize, Vec<[Point3<f64>; 3]>)> = Vec::new();
    for (link, tris) in primgrasp_viz::drawing::robot_parts(robot) {
        parts.push((link, hulls.triangles(link).unwrap_or(tris)));
    }
    let mut part_colors = Vec::new();
    for (i, tris) in object_tris.into_iter().enumerate() {
        part_colors.push((parts.len(), color(i)));
        parts.push((n + i, tris));
    }
    let frames: Vec<Vec<nalgebra::Isometry3<f64>>> = report
        .frames
        .iter()
        .map(|f| {
            let mut poses = primgrasp_sim::link_poses(robot, &f.q, &f.fingers);
            poses.extend(f.objects.iter().map(pose7));
            poses
        })
        .collect();
    let tool = report
        .frames
        .iter()
        .map(|f| Point3::from(robot.arm.fk(&f.q).translation.vector))
        .collect();
    let dt = match report.frames.as_slice() {
        [a, b, ..] => b.t_s - a.t_s,
        _ => 0.05,
    };
    d.animation = Some(Animation {
        parts,
        frames,
        dt,
        tool,
        part_colors,
    });
    d.focus = Some((
        Point3::new(lo.x.min(-0.1), lo.y, lo.z - 0.02),
        Point3::new(hi.x, hi.y, lo.z + 0.6),
    ));
    d
}

fn pose7(v: &[f64; 7]) -> nalgebra::Isometry3<f64> {
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(v[0], v[1], v[2]),
        nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(v[6], v[3], v[4], v[5])),
    )
}
