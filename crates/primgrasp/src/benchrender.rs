//! `primgrasp bench render`: time to draw the pictures, built-in synthetic scenes and a pick.

use anyhow::Result;
use std::time::Instant;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Times `render` (projection, z-buffer, text) and PNG encoding at 640×480 and 1280×720, and
/// the HTML page, on the detect drawing of every built-in scene and on a pick drawing.
pub fn run(runs: usize, quiet: bool) -> Result<()> {
    let gripper = primgrasp_grasp::Gripper::MICO;
    let mut drawings = Vec::new();
    for name in ["default", "primitives", "mug"] {
        let scan = primgrasp_synth::render(&primgrasp_synth::SceneSpec::builtin(name)?, 1)?;
        let (scene, det, _) = crate::pipeline::detect_scan(&scan, &gripper)?;
        let d = crate::pictures::detect_drawing(name, &scan.cloud, &scene, &det, &gripper);
        drawings.push((format!("detect {name}"), d));
    }
    let pick = std::path::Path::new("scenes/pick/three_primitives.toml");
    if pick.is_file() {
        primgrasp_ompl_sys::load()?;
        primgrasp_ompl_sys::set_log_level(primgrasp_ompl_sys::log::ERROR);
        primgrasp_ompl_sys::set_seed(1);
        let (input, _) = crate::pickcmd::scene_input(pick, None)?;
        let out = crate::pickcmd::run_pick(&input, true)?;
        drawings.push((
            "pick three_primitives".into(),
            crate::pickcmd::pick_drawing(&input, &out),
        ));
    } else {
        eprintln!("note: scenes/pick not found (run from the repository root); no pick drawing");
    }
    println!("render, median of {runs} runs, 1 thread (ms)");
    println!("| drawing | points | lines | triangles | render 640×480 | PNG 640×480 | render 1280×720 | PNG 1280×720 | HTML page |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut all = Vec::new();
    let mut progress =
        crate::progress::Progress::new("bench render", "drawings", drawings.len() as u64, quiet);
    for (name, d) in &drawings {
        progress.inc();
        let mut cols = Vec::new();
        for (w, h) in [(640, 480), (1280, 720)] {
            let (mut r, mut e) = (Vec::new(), Vec::new());
            for _ in 0..=runs {
                let t = Instant::now();
                let (c, _) = primgrasp_viz::render(d, w, h)?;
                let rt = t.elapsed().as_secs_f64() * 1e3;
                let t = Instant::now();
                let bytes = primgrasp_viz::png_bytes(&c, std::path::Path::new("bench.png"))?;
                std::hint::black_box(bytes);
                r.push(rt);
                e.push(t.elapsed().as_secs_f64() * 1e3);
            }
            // The first run warms up.
            r.remove(0);
            e.remove(0);
            if w == 640 {
                all.push(median(&mut r.clone()));
            }
            cols.push(median(&mut r));
            cols.push(median(&mut e));
        }
        let mut hm = Vec::new();
        for _ in 0..runs.max(1) {
            let t = Instant::now();
            std::hint::black_box(primgrasp_viz::html::page(d));
            hm.push(t.elapsed().as_secs_f64() * 1e3);
        }
        println!(
            "| {name} | {} | {} | {} | **{:.1}** | {:.1} | {:.1} | {:.1} | {:.1} |",
            d.points.len(),
            d.lines.len(),
            d.triangles.len(),
            cols[0],
            cols[1],
            cols[2],
            cols[3],
            median(&mut hm)
        );
    }
    progress.finish();
    println!(
        "median render at 640×480 over {} drawings: {:.1} ms (target ≤ 50 ms)",
        all.len(),
        median(&mut all)
    );
    Ok(())
}
