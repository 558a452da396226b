//! Criterion benchmarks of segmentation's stages (paper §III) on a synthetic 640×480 frame with
//! three objects and, when `../shared` is beside the checkout, on the mOSD scene learn33.
//! `cargo bench -p primgrasp --bench segment`; `primgrasp bench segment` prints the same stages
//! as a table with peak memory.
#![allow(missing_docs, clippy::expect_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nalgebra::Point3;
use primgrasp_cloud::filters::{ror_then_mls, voxel_grid};
use primgrasp_cloud::frames::Pose;
use primgrasp_cloud::Cloud;
use primgrasp_segment::cluster::{euclidean_clusters, ClusterMethod};
use primgrasp_segment::plane::ransac_plane;
use primgrasp_segment::{segment, SegmentParams};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

fn inputs() -> Vec<(String, Cloud, Option<Pose>, Option<PathBuf>)> {
    let scan = primgrasp_synth::render(
        &primgrasp_synth::SceneSpec::builtin("default").expect("builtin"),
        1,
    )
    .expect("render");
    let mut v = vec![(
        "synthetic".to_string(),
        scan.cloud,
        Some(scan.base_from_camera),
        None,
    )];
    let real =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/clouds/learn33.pcd");
    match primgrasp_cloud::io::read_cloud(&real) {
        Ok(c) => v.push(("learn33".to_string(), c, None, Some(real))),
        Err(_) => eprintln!("note: ../shared absent; benchmarking the synthetic frame only"),
    }
    v
}

fn stages(c: &mut Criterion) {
    let params = SegmentParams::default();
    let mut g = c.benchmark_group("segment");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    for (name, cloud, pose, path) in inputs() {
        if let Some(p) = &path {
            g.bench_with_input(BenchmarkId::new("load", &name), p, |b, p| {
                b.iter(|| primgrasp_cloud::io::read_cloud(black_box(p)))
            });
        }
        let scene = segment(&cloud, pose.as_ref(), &params).expect("segment");
        let cand: Vec<u32> = cloud.finite_indices();
        g.bench_with_input(BenchmarkId::new("plane", &name), &(), |b, _| {
            b.iter(|| ransac_plane(black_box(&cloud.points), &cand, &params.ransac, |_| true))
        });
        let above: Vec<Point3<f64>> = scene
            .objects
            .iter()
            .flat_map(|o| o.raw_points.iter().copied())
            .collect();
        g.bench_with_input(BenchmarkId::new("clustering", &name), &(), |b, _| {
            b.iter(|| {
                euclidean_clusters(
                    black_box(&above),
                    params.cluster_tolerance,
                    100,
                    usize::MAX,
                    ClusterMethod::Fast,
                    None,
                )
            })
        });
        g.bench_with_input(BenchmarkId::new("outliers_mls", &name), &(), |b, _| {
            b.iter(|| {
                for o in &scene.objects {
                    let grid = voxel_grid(&o.raw_points, params.voxel_leaf);
                    black_box(ror_then_mls(
                        &grid.centroids,
                        params.ror_radius,
                        params.ror_min_neighbors,
                        params.mls.as_ref(),
                    ));
                }
            })
        });
        g.bench_with_input(BenchmarkId::new("total", &name), &(), |b, _| {
            b.iter(|| segment(black_box(&cloud), pose.as_ref(), &params))
        });
    }
    g.finish();
}

/// Classification, fits and grasps per object (paper §IV), on the objects of each input.
fn detection(c: &mut Criterion) {
    let shape = primgrasp_shape::classify::ShapeParams::default();
    let mut g = c.benchmark_group("detect");
    g.sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500));
    for (name, cloud, pose, _) in inputs() {
        let scene = segment(&cloud, pose.as_ref(), &SegmentParams::default()).expect("segment");
        let cam = Point3::from(scene.base_from_camera.translation.vector);
        g.bench_with_input(
            BenchmarkId::new("shape_and_grasps_all_objects", &name),
            &(),
            |b, _| {
                b.iter(|| {
                    for o in &scene.objects {
                        if let Ok(s) = primgrasp_shape::classify::analyse(
                            black_box(&o.points),
                            &o.voxels,
                            &cam,
                            &shape,
                        ) {
                            black_box(primgrasp_grasp::grasps(&s, &primgrasp_grasp::Gripper::MICO));
                        }
                    }
                })
            },
        );
        g.bench_with_input(BenchmarkId::new("frame", &name), &(), |b, _| {
            b.iter(|| {
                primgrasp::pipeline::detect(
                    black_box(&cloud),
                    pose.as_ref(),
                    &SegmentParams::default(),
                    &shape,
                    &primgrasp_grasp::Gripper::MICO,
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, stages, detection);
criterion_main!(benches);
