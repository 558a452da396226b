//! `--viz FILE.png` and `--html FILE.html`: drawings of what `segment`, `detect`, `feasible`
//! and `pick` found, built from their results (the drawing and rendering are primgrasp-viz's).

use crate::report::Detection;
use anyhow::{Context, Result};
use clap::Args;
use nalgebra::Point3;
use primgrasp_cloud::Cloud;
use primgrasp_grasp::Gripper;
use primgrasp_plan::pick::{Attempt, Plan};
use primgrasp_plan::Verdict;
use primgrasp_robot::Robot;
use primgrasp_segment::TableScene;
use primgrasp_viz::{palette, Animation, Drawing};
use std::path::PathBuf;

/// The picture options every drawing command takes.
#[derive(Args, Debug, Clone, Default)]
pub struct VizArgs {
    /// Write a PNG with an oblique view from the camera and a top view.
    #[arg(long, value_name = "FILE.png")]
    pub viz: Option<PathBuf>,
    /// Size of the --viz PNG, WIDTHxHEIGHT px.
    #[arg(long, default_value = "1280x720", value_name = "WxH")]
    pub viz_size: String,
    /// Write a self-contained, orbitable HTML view (no network; the plan animated).
    #[arg(long, value_name = "FILE.html")]
    pub html: Option<PathBuf>,
}

impl VizArgs {
    /// Whether anything is to be drawn.
    pub fn wanted(&self) -> bool {
        self.viz.is_some() || self.html.is_some()
    }

    /// Checks the size before any work is done.
    pub fn check(&self) -> Result<(usize, usize)> {
        let (w, h) = primgrasp_viz::parse_size(&self.viz_size).map_err(anyhow::Error::msg)?;
        if !(320..=8192).contains(&w) || !(240..=8192).contains(&h) {
            anyhow::bail!(
                "--viz-size {w}x{h}: need a width of 320 to 8192 px and a height of 240 to 8192 px"
            );
        }
        for p in [&self.viz, &self.html].into_iter().flatten() {
            check_folder(p)?;
        }
        Ok((w, h))
    }

    /// Writes the PNG and the HTML asked for; prints where, unless `quiet`.
    pub fn write(&self, d: &Drawing, quiet: bool) -> Result<()> {
        let (w, h) = self.check()?;
        if let Some(p) = &self.viz {
            primgrasp_viz::write_png(d, p, w, h).with_context(|| p.display().to_string())?;
            if !quiet {
                eprintln!("wrote {}", p.display());
            }
        }
        if let Some(p) = &self.html {
            primgrasp_viz::html::write_html(d, p).with_context(|| p.display().to_string())?;
            if !quiet {
                eprintln!("wrote {}", p.display());
            }
        }
        Ok(())
    }
}

/// The cloud by role.
pub fn scene_drawing(title: &str, cloud: &Cloud, scene: &TableScene) -> Drawing {
    let mut d = Drawing::new(title);
    d.add_scene(cloud, scene);
    d
}

/// The cloud by role, the fitted primitives and every grasp coloured by kind: `detect`'s picture.
pub fn detect_drawing(
    title: &str,
    cloud: &Cloud,
    scene: &TableScene,
    det: &[Detection],
    gripper: &Gripper,
) -> Drawing {
    let mut d = scene_drawing(title, cloud, scene);
    add_detections(&mut d, scene, det, gripper, &GraspStyle::Kind);
    d
}

/// How a grasp is coloured and labelled.
pub enum GraspStyle<'a> {
    /// By kind, labelled with the grasp's label.
    Kind,
    /// Feasible green, rejected red with the reason; one verdict list per object.
    Verdicts(&'a [Vec<Verdict>]),
    /// After a pick: the picked grasp black, the rest by their attempt's outcome; grasps of
    /// objects that were not candidates (not the scene's target) grey.
    Attempts(&'a [Attempt], Option<(usize, usize)>, &'a [usize]),
}

/// The fitted primitives and every grasp.
pub fn add_detections(
    d: &mut Drawing,
    scene: &TableScene,
    det: &[Detection],
    gripper: &Gripper,
    style: &GraspStyle<'_>,
) {
    // Grasp legend entries go after the objects'.
    let mut grasp_legend: Vec<(primgrasp_viz::raster::Rgb, String)> = Vec::new();
    for (k, (o, r)) in scene.objects.iter().zip(det).enumerate() {
        let Ok((shape, grasps)) = r else {
            d.legend_entry(
                palette::shade_dark(palette::object(k)),
                format!("object {}: no primitive", o.id),
            );
            continue;
        };
        d.add_primitive(k, o.id, shape);
        for (gi, g) in grasps.iter().enumerate() {
            let (color, label, legend) = match style {
                GraspStyle::Kind => (
                    palette::grasp(g.kind),
                    g.label.to_string(),
                    format!("{} grasp", g.kind.name()),
                ),
                GraspStyle::Verdicts(v) => match v.get(k).and_then(|v| v.get(gi)) {
                    Some(Verdict::Feasible { .. }) => (
                        palette::FEASIBLE,
                        format!("{}: ok", g.label),
                        "feasible grasp".into(),
                    ),
                    Some(Verdict::Rejected { reason, .. }) => (
                        palette::REJECTED,
                        reason.code().to_string(),
                        "rejected grasp (reason)".into(),
                    ),
                    None => (
                        palette::grasp(g.kind),
                        g.label.to_string(),
                        format!("{} grasp", g.kind.name()),
                    ),
                },
                GraspStyle::Attempts(a, picked, candidates) => {
                    if !candidates.contains(&o.id) {
                        (
                            palette::NOT_TARGET,
                            format!("{}: not the target", g.label),
                            "grasp of an object not targeted".into(),
                        )
                    } else if *picked == Some((o.id, gi)) {
                        (
                            palette::PICKED,
                            format!("picked: {}", g.label),
                            "picked grasp".into(),
                        )
                    } else {
                        match a
                            .iter()
                            .find(|x| x.object_id == o.id && x.grasp_index == gi)
                        {
                            Some(x) => (
                                palette::REJECTED,
                                short_reason(&x.outcome),
                                "rejected grasp (reason)".into(),
                            ),
                            None => (
                                palette::FEASIBLE,
                                format!("{}: not tried", g.label),
                                "feasible grasp, not needed".into(),
                            ),
                        }
                    }
                }
            };
            if !grasp_legend
                .iter()
                .any(|(c, t)| *c == color && *t == legend)
            {
                grasp_legend.push((color, legend));
            }
            d.add_grasp(g, gripper, color, Some(label));
        }
    }
    for (c, t) in grasp_legend {
        d.legend_entry(c, t);
    }
}

/// The code of an attempt's outcome (`out_of_reach: …` → `out_of_reach`), or its first words.
fn short_reason(o: &primgrasp_plan::AttemptOutcome) -> String {
    use primgrasp_plan::AttemptOutcome;
    match o {
        AttemptOutcome::Failed { detail, .. } => detail.chars().take(32).collect(),
        other => other.code().to_string(),
    }
}

/// The robot at the start, the pre-grasp and the grasp, the tool path, and the animation.
pub fn add_plan(d: &mut Drawing, robot: &Robot, start: &[f64], plan: &Plan) {
    let at = |i: usize| plan.points.get(i).map_or(start, |q| q.as_slice());
    d.add_robot(robot, start, palette::ROBOT_START);
    d.add_robot(robot, at(plan.pregrasp_index), palette::ROBOT_PREGRASP);
    d.add_robot(robot, at(plan.grasp_index), palette::ROBOT_GRASP);
    d.legend_entry(palette::ROBOT_START, "robot: start");
    d.legend_entry(palette::ROBOT_PREGRASP, "pre-grasp");
    d.legend_entry(palette::ROBOT_GRASP, "grasp");
    let tool: Vec<Point3<f64>> = plan
        .points
        .iter()
        .map(|q| Point3::from(robot.arm.fk(q).translation.vector))
        .collect();
    d.add_path(
        &tool,
        palette::PATH,
        &[
            (plan.pregrasp_index, palette::ROBOT_PREGRASP),
            (plan.grasp_index, palette::ROBOT_GRASP),
        ],
    );
    d.legend_entry(palette::PATH, "tool path");
    // 25 frames per second for the HTML view.
    let every = ((0.04 / plan.dt).round() as usize).max(1);
    let mut frames = Vec::new();
    let mut tools = Vec::new();
    for (i, q) in plan.points.iter().enumerate() {
        if i % every == 0 || i + 1 == plan.points.len() {
            let mut poses = Vec::new();
            robot.tree.link_poses(q, &mut poses);
            frames.push(poses);
            tools.push(tool[i]);
        }
    }
    d.animation = Some(Animation {
        parts: primgrasp_viz::drawing::robot_parts(robot),
        frames,
        dt: plan.dt * every as f64,
        tool: tools,
        part_colors: Vec::new(),
    });
}

/// An output file's folder exists (checked before the work, so that a mistyped path fails at
/// once, with no file written).
pub fn check_folder(p: &std::path::Path) -> Result<()> {
    if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            anyhow::bail!(
                "{}: the folder {} does not exist",
                p.display(),
                dir.display()
            );
        }
    }
    Ok(())
}
