//! Per-object IoU of the clusters against the mOSD labels (label / 10 ≥ 2 is an object).
//!
//! `cargo run --release -p primgrasp-segment --example iou -- FILE.pcd...`
use std::collections::BTreeMap;
fn main() {
    let tol: f64 = std::env::var("TOL")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(0.02);
    let params = primgrasp_segment::SegmentParams {
        cluster_tolerance: tol,
        ..Default::default()
    };
    let (mut matched, mut total) = (0, 0);
    for path in std::env::args().skip(1) {
        let Ok(cloud) = primgrasp_cloud::io::read_cloud(std::path::Path::new(&path)) else {
            continue;
        };
        let Some(labels) = cloud.label.clone() else {
            continue;
        };
        let scene = match primgrasp_segment::segment(&cloud, None, &params) {
            Ok(s) => s,
            Err(e) => {
                println!("{path}: {e}");
                continue;
            }
        };
        let mut truth: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for (i, &l) in labels.iter().enumerate() {
            if l / 10 >= 2 && primgrasp_cloud::is_finite(&cloud.points[i]) {
                truth.entry(l / 10).or_default().push(i as u32);
            }
        }
        let mut line = format!(
            "{}:",
            std::path::Path::new(&path)
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
        );
        for (k, t) in &truth {
            let ts: std::collections::HashSet<u32> = t.iter().copied().collect();
            let best = scene
                .objects
                .iter()
                .map(|o| {
                    let inter = o.indices.iter().filter(|i| ts.contains(i)).count();
                    inter as f64 / (o.indices.len() + t.len() - inter) as f64
                })
                .fold(0.0, f64::max);
            line += &format!(" {k}:{best:.2}({})", t.len());
            total += 1;
            if best >= 0.5 {
                matched += 1;
            } else if std::env::var("VERBOSE").is_ok() {
                // Which cluster holds most of it, who else is in it, and how high it starts.
                let holder = scene
                    .objects
                    .iter()
                    .max_by_key(|o| o.indices.iter().filter(|i| ts.contains(i)).count());
                let low = t
                    .iter()
                    .map(|&i| {
                        scene.plane.signed_distance(
                            &(scene.base_from_camera
                                * primgrasp_cloud::frames::p64(&cloud.points[i as usize])),
                        )
                    })
                    .fold(f64::INFINITY, f64::min);
                let mut others = BTreeMap::new();
                if let Some(o) = holder {
                    for &i in &o.indices {
                        let l = labels[i as usize] / 10;
                        if l != *k {
                            *others.entry(l).or_insert(0) += 1;
                        }
                    }
                }
                println!("  miss {k}: lowest point {:.0} mm above the table; shares its cluster with {:?}", low * 1000.0, others);
            }
        }
        println!("{line}  [{} clusters]", scene.objects.len());
    }
    println!("tolerance {tol}: {matched} of {total} labelled objects matched with IoU >= 0.5");
}
