//! Real clouds from `../shared/data/clouds` against published figures and the mOSD labels.
use crate::common::shared_cloud;
use nalgebra::Vector3;
use primgrasp_cloud::io::read_cloud;
use primgrasp_segment::cluster::ClusterMethod;
use primgrasp_segment::{segment, SegmentParams};
use std::collections::{BTreeMap, HashSet};

const MOSD: [&str; 8] = [
    "learn10.pcd",
    "learn33.pcd",
    "learn44.pcd",
    "test18.pcd",
    "test31.pcd",
    "test38.pcd",
    "test45.pcd",
    "test55.pcd",
];

#[test]
fn every_shared_cloud_reads_with_the_finite_counts_pcl_reports() {
    // Finite-point counts from the PCL reference's `n_finite` (anchors/pcl_pipeline/README.md).
    let want = [
        ("learn10.pcd", 208763),
        ("learn33.pcd", 179131),
        ("learn44.pcd", 174620),
        ("milk_cartoon_all_small_clorox.pcd", 241407),
        ("table_scene_mug_stereo_textured.pcd", 209280),
        ("test18.pcd", 194079),
        ("test31.pcd", 170909),
        ("test38.pcd", 173437),
        ("test45.pcd", 173769),
        ("test55.pcd", 175178),
    ];
    for (name, finite) in want {
        let Some(p) = shared_cloud(name) else { return };
        let c = read_cloud(&p).unwrap();
        assert_eq!((c.width, c.height), (640, 480), "{name}");
        assert_eq!(c.finite_count(), finite, "{name}");
        assert!(c.rgba.is_some(), "{name} has rgba");
        assert_eq!(
            c.label.is_some(),
            name.starts_with("learn") || name.starts_with("test"),
            "{name} label field"
        );
    }
}

#[test]
fn mug_scene_plane_matches_pcl_tutorial_and_the_mug_is_one_cluster() {
    let Some(p) = shared_cloud("table_scene_mug_stereo_textured.pcd") else {
        return;
    };
    let c = read_cloud(&p).unwrap();
    let s = segment(&c, None, &SegmentParams::default()).unwrap();
    // PCL's cylinder-segmentation tutorial: plane ±(−0.0162, 0.8377, 0.5459), d = −0.5288.
    let pcl_n = Vector3::new(-0.0162, 0.8377, 0.5459);
    let (n, d) = (s.plane_camera.normal, s.plane_camera.d);
    let sign = if n.dot(&pcl_n) > 0.0 { 1.0 } else { -1.0 };
    let angle = (n * sign).angle(&pcl_n).to_degrees();
    assert!(angle < 3.0, "plane normal {n} is {angle:.2}° from PCL's");
    assert!(
        (d * sign - -0.5288).abs() < 0.01,
        "plane offset {d} vs PCL's ∓0.5288"
    );
    // The mug stands at about 0.6 m from the foot point; it is one cluster of ~15 k points and
    // ~0.11 m tall (a 0.1 m mug, minus the 1 cm band, plus noise).
    let mug = &s.objects[0];
    assert!(mug.indices.len() > 12_000, "{}", mug.indices.len());
    assert!(
        (2.0 * mug.bounds.half_extents.z - 0.11).abs() < 0.02,
        "height {}",
        2.0 * mug.bounds.half_extents.z
    );
    assert!(
        s.objects[1..].iter().all(|o| o.indices.len() < 1000),
        "nothing else mug-sized"
    );
}

/// Labelled mOSD objects that no cluster matches with IoU ≥ 0.5 at the default settings, and why.
/// Euclidean clustering joins objects that touch; the stack split (`primgrasp_segment::stack`)
/// separates an object standing on another when the lower one's top shows around it (test18's
/// boxes, test31's Pringles can on the tin, test45's container on the flat box and small box on
/// the tin, test55's objects 6 and 12), and the concave split (`primgrasp_segment::concave`)
/// objects that touch at a crease (test45's flat box against the cereal box); these are the
/// cases left in the eight scenes.
const KNOWN_MISSES: &[(&str, u32, &str)] = &[
    (
        "test38.pcd",
        2,
        "touching: the can lying on its side touches the tin standing on its rim (label 3); detection's split separates them, segmentation does not",
    ),
    (
        "test55.pcd",
        5,
        "stacked and touching: the stack split cuts it where object 4 lies on it (IoU 0.48)",
    ),
    (
        "test55.pcd",
        4,
        "stacked: lies on object 5, 51 mm above the table; split off, it takes part of object 5's top with it",
    ),
];

#[test]
fn mosd_objects_are_matched_by_clusters_with_iou_at_least_half() {
    let mut matched = 0;
    let mut total = 0;
    for name in MOSD {
        let Some(p) = shared_cloud(name) else { return };
        let c = read_cloud(&p).unwrap();
        let labels = c.label.clone().unwrap();
        let s = segment(&c, None, &SegmentParams::default()).unwrap();
        let mut truth: BTreeMap<u32, HashSet<u32>> = BTreeMap::new();
        for (i, &l) in labels.iter().enumerate() {
            if l / 10 >= 2 && primgrasp_cloud::is_finite(&c.points[i]) {
                truth.entry(l / 10).or_default().insert(i as u32);
            }
        }
        for (k, t) in &truth {
            let iou = s
                .objects
                .iter()
                .map(|o| {
                    let inter = o.indices.iter().filter(|i| t.contains(i)).count();
                    inter as f64 / (o.indices.len() + t.len() - inter) as f64
                })
                .fold(0.0, f64::max);
            total += 1;
            let known = KNOWN_MISSES.iter().find(|m| m.0 == name && m.1 == *k);
            if iou >= 0.5 {
                matched += 1;
                if let Some(m) = known {
                    eprintln!("note: {name} object {k} now matches (IoU {iou:.2}); KNOWN_MISSES lists it: {}", m.2);
                }
            } else {
                assert!(
                    known.is_some(),
                    "{name}: object {k} ({} points) best IoU {iou:.2} < 0.5",
                    t.len()
                );
            }
        }
    }
    assert_eq!(total, 39, "the eight scenes hold 39 labelled objects");
    // 30 with the paper's clusters alone (`split_stacked: None`).
    assert!(matched >= 35, "{matched} of 39 matched");
}

#[test]
fn organized_fast_clustering_equals_kdtree_clustering_on_real_scenes() {
    for name in [
        "learn33.pcd",
        "test55.pcd",
        "table_scene_mug_stereo_textured.pcd",
    ] {
        let Some(p) = shared_cloud(name) else { return };
        let c = read_cloud(&p).unwrap();
        let fast = segment(&c, None, &SegmentParams::default()).unwrap();
        let slow = segment(
            &c,
            None,
            &SegmentParams {
                cluster_method: ClusterMethod::KdTree,
                ..SegmentParams::default()
            },
        )
        .unwrap();
        assert_eq!(fast.objects.len(), slow.objects.len(), "{name}");
        for (a, b) in fast.objects.iter().zip(&slow.objects) {
            assert!(
                a.indices == b.indices,
                "{name}: object {} differs ({} vs {} points)",
                a.id,
                a.indices.len(),
                b.indices.len()
            );
        }
    }
}
