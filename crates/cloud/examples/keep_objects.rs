//! Keeps the N labelled objects of a labelled scan that have the most points and removes the
//! others (their points become missing, NaN, as a sensor's invalid pixels), so that one real
//! scene can be timed with fewer objects on the same table, sensor and range
//! ([`Cloud::keep_largest_objects`](primgrasp_cloud::Cloud::keep_largest_objects)):
//! `./x bench-clutter` times mOSD's test55 (14 labelled objects) with its 3 and 10 largest.
//!
//! Labels are mOSD's (object k is the points with label ÷ 10 = k, for labels ≥ 20; below are the
//! table and background) or, with `--synth`, the project's synthetic scans' (every label ≥ 1
//! is an object).
//!
//! `cargo run -p primgrasp-cloud --example keep_objects -- IN.pcd N OUT.pcd [--synth]`
use primgrasp_cloud::pcd::{write_pcd, DataFormat};
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let synth = args.iter().any(|a| a == "--synth");
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let [input, n, output] = pos[..] else {
        eprintln!("usage: keep_objects IN.pcd N OUT.pcd [--synth]");
        std::process::exit(2);
    };
    if let Err(e) = run(Path::new(input), n, Path::new(output), synth) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run(input: &Path, n: &str, output: &Path, synth: bool) -> Result<(), String> {
    let keep: usize = n
        .parse()
        .ok()
        .filter(|&k| k > 0)
        .ok_or_else(|| format!("N = {n:?}: need a whole number of objects, at least 1"))?;
    let mut cloud = primgrasp_cloud::io::read_cloud(input).map_err(|e| e.to_string())?;
    let (kept, removed) = cloud
        .keep_largest_objects(keep, |l| {
            if synth {
                (l >= 1).then_some(l)
            } else {
                (l >= 20).then_some(l / 10)
            }
        })
        .map_err(|e| format!("{}: {e}", input.display()))?;
    write_pcd(output, &cloud, DataFormat::BinaryCompressed).map_err(|e| e.to_string())?;
    println!(
        "{}: kept objects {kept:?} ({removed} points of the others removed) -> {}",
        input.display(),
        output.display()
    );
    Ok(())
}
