//! The main job from Rust instead of the command line: read a pick scene, detect, check
//! feasibility, plan, and print the chosen grasp and the plan's figures.
//!
//!     cargo run --release -p primgrasp --example pick_from_rust -- scenes/pick/three_primitives.toml
use primgrasp::pickcmd::{plan_json, run_pick, scene_input};
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let scene = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("scenes/pick/three_primitives.toml"));
    let (input, _) = scene_input(&scene, None)?;
    let out = run_pick(&input, false)?;
    for a in &out.attempts {
        println!(
            "object {} grasp {} ({}): {}",
            a.object_id, a.grasp_index, a.label, a.outcome
        );
    }
    let Some(plan) = out.plan else {
        anyhow::bail!("{}: nothing can be picked", scene.display());
    };
    let json = plan_json(&input.robot, &plan, false);
    println!(
        "picked object {} with its {} grasp: {} points at {} Hz, {:.2} s; pre-grasp at sample {}, grasp at {}, lifted at {}",
        plan.object_id,
        plan.grasp.label,
        json.points.len(),
        1.0 / plan.dt,
        plan.lift_index as f64 * plan.dt,
        plan.pregrasp_index,
        plan.grasp_index,
        plan.lift_index
    );
    Ok(())
}
