//! The calibration behind the Δ classifier's neighbourhood: Table I accuracy and Δ per class
//! over the synthetic test set (one run per pose configuration), for several neighbourhoods and
//! weightings. `cargo run --release -p primgrasp --example delta_sweep`
use primgrasp::eval::{catalogue, correct, object, poses};
use primgrasp_segment::{segment, SegmentParams};
use primgrasp_shape::variation::{
    delta, surface_variation, Neighbourhood, TableOne, VariationParams, Weighting,
};
use primgrasp_synth::{render, SceneSpec};
use std::collections::BTreeMap;

fn main() {
    let settings: Vec<(String, Neighbourhood, Weighting)> = {
        let mut v = Vec::new();
        for r in [0.01, 0.015, 0.02, 0.025, 0.03] {
            for w in [Weighting::Uniform, Weighting::Gaussian] {
                v.push((
                    format!("radius {:.0} mm {:?}", r * 1e3, w),
                    Neighbourhood::Radius(r),
                    w,
                ));
            }
        }
        for k in [15, 30, 50] {
            v.push((
                format!("k = {k} Uniform"),
                Neighbourhood::Knn(k),
                Weighting::Uniform,
            ));
        }
        v
    };
    // Render and segment once; keep each object's filtered points.
    let mut objs = Vec::new();
    let dir = std::path::Path::new("../shared/data/meshes");
    for (ei, e) in catalogue().iter().enumerate() {
        for (pi, p) in poses(e).iter().enumerate() {
            let spec = SceneSpec {
                objects: vec![object(e, *p, [0.45, 0.0], dir)],
                ..SceneSpec::default()
            };
            let Ok(scan) = render(&spec, (ei * 10 + pi) as u64) else {
                continue;
            };
            let Ok(s) = segment(
                &scan.cloud,
                Some(&scan.base_from_camera),
                &SegmentParams::default(),
            ) else {
                continue;
            };
            if let Some(o) = s.objects.first() {
                objs.push((e.clone(), o.points.clone()));
            }
        }
    }
    println!("{} object views", objs.len());
    println!("| neighbourhood | accuracy | mean Δ sphere | mean Δ cylinder | mean Δ box |");
    println!("|---|---:|---:|---:|---:|");
    for (name, nb, w) in settings {
        let vp = VariationParams {
            neighbourhood: nb,
            weighting: w,
            delta_threshold: 0.01,
            trim_upper_quartile: true,
        };
        let mut ok = 0;
        let mut by: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
        for (e, pts) in &objs {
            let d = delta(&surface_variation(pts, &vp), &vp).unwrap_or(1.0);
            if correct(e, TableOne::default().classify(d)) {
                ok += 1;
            }
            by.entry(e.class.name()).or_default().push(d);
        }
        let m = |k: &str| {
            by.get(k)
                .map_or(f64::NAN, |v| v.iter().sum::<f64>() / v.len() as f64)
        };
        println!(
            "| {name} | {:.1} % | {:.2} | {:.2} | {:.2} |",
            100.0 * ok as f64 / objs.len() as f64,
            m("sphere"),
            m("cylinder"),
            m("box")
        );
    }
}
