//! The measurement behind the default voxel leaf and MLS radius: RMS distance from the filtered
//! object points to the true surfaces (analytic spheres, cylinders and boxes of the `primitives`
//! and `default` scenes, Kinect noise, 5 seeds), with the segmentation time, for a grid of
//! (voxel leaf, MLS radius). `cargo run --release -p primgrasp --example mls_sweep`
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use primgrasp_cloud::filters::MlsParams;
use primgrasp_segment::{segment, SegmentParams};
use primgrasp_synth::{render, ObjectTruth, SceneSpec};

fn pose(t: &ObjectTruth) -> Isometry3<f64> {
    let v = t.base_from_object;
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(v[6], v[3], v[4], v[5])),
    )
}

/// Distance from `p` (base frame) to the object's true surface.
fn surface_distance(t: &ObjectTruth, p: &Point3<f64>) -> f64 {
    let q = pose(t).inverse() * p;
    match t.primitive.as_str() {
        "sphere" => (q.coords.norm() - t.radius.unwrap_or(0.0)).abs(),
        "cylinder" => {
            let (r, h) = (t.radius.unwrap_or(0.0), t.height.unwrap_or(0.0) / 2.0);
            let rad = (q.x * q.x + q.y * q.y).sqrt();
            let (dr, dz) = (rad - r, q.z.abs() - h);
            if dr <= 0.0 && dz <= 0.0 {
                (-dr).min(-dz)
            } else {
                (dr.max(0.0).powi(2) + dz.max(0.0).powi(2)).sqrt()
            }
        }
        _ => {
            let e = Vector3::from(t.size.unwrap_or([0.0; 3])) / 2.0;
            let d = q.coords.abs() - e;
            if d.max() <= 0.0 {
                -d.max()
            } else {
                d.sup(&Vector3::zeros()).norm()
            }
        }
    }
}

fn main() {
    let scenes = ["primitives", "default"];
    println!("| voxel leaf (mm) | MLS radius (mm) | RMS to true surface (mm) | filtered points | segmentation (ms, median) |");
    println!("|---:|---:|---:|---:|---:|");
    for leaf in [0.0, 0.003, 0.005, 0.006, 0.007] {
        for mls in [0.0, 0.01, 0.015, 0.02, 0.03] {
            // The concave split's neighbour radius follows the leaf (1.5 voxels, its default's
            // ratio at 5 mm), or at a coarser leaf a voxel's diagonal neighbours fall outside it.
            let d = SegmentParams::default();
            let params = SegmentParams {
                voxel_leaf: leaf,
                mls: (mls > 0.0).then(|| MlsParams::new(mls)),
                split_concave: d
                    .split_concave
                    .map(|c| primgrasp_segment::concave::ConcaveSplit {
                        radius: c.radius.max(1.5 * leaf),
                        ..c
                    }),
                ..d
            };
            let (mut se, mut n, mut times) = (0.0, 0usize, Vec::new());
            for name in scenes {
                let Ok(spec) = SceneSpec::builtin(name) else {
                    return;
                };
                for seed in 0..5 {
                    let Ok(scan) = render(&spec, seed) else {
                        return;
                    };
                    let Ok(s) = segment(&scan.cloud, Some(&scan.base_from_camera), &params) else {
                        continue;
                    };
                    times.push(s.timings.total);
                    let labels = scan.cloud.label.clone().unwrap_or_default();
                    for o in &s.objects {
                        // The truth object that owns most of the cluster's points.
                        let Some(t) = scan.truth.objects.iter().max_by_key(|t| {
                            o.indices
                                .iter()
                                .filter(|&&i| labels[i as usize] == t.label)
                                .count()
                        }) else {
                            continue;
                        };
                        for p in &o.points {
                            se += surface_distance(t, p).powi(2);
                            n += 1;
                        }
                    }
                }
            }
            times.sort_by(|a, b| a.total_cmp(b));
            println!(
                "| {:.0} | {:.0} | {:.2} | {} | {:.1} |",
                leaf * 1e3,
                mls * 1e3,
                (se / n.max(1) as f64).sqrt() * 1e3,
                n,
                times[times.len() / 2]
            );
        }
    }
}
