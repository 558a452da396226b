//! Segmentation against the generator's ground truth.
use crate::common::shared_dir;
use nalgebra::Point3;
use primgrasp_cloud::Cloud;
use primgrasp_segment::{segment, SegmentError, SegmentParams, TableScene};
use primgrasp_synth::{render, ObjectSpec, Scan, SceneSpec};

/// Segments a scan in its known base frame at the default parameters.
fn segment_scan(scan: &Scan) -> TableScene {
    segment(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &SegmentParams::default(),
    )
    .unwrap()
}

/// Checks one scan: as many objects as the truth; each truth object's cluster (the one holding
/// most of its labelled points) has its centroid within 1.5 cm of the visible-surface centroid;
/// no table or floor point in any object.
fn check(scan: &Scan, scene: &TableScene, what: &str) {
    check_with(scan, scene, what, 0.99)
}

/// [`check`], with clusters of at least `min_purity`.
fn check_with(scan: &Scan, scene: &TableScene, what: &str, min_purity: f64) {
    let labels = scan.cloud.label.as_ref().unwrap();
    assert_eq!(
        scene.objects.len(),
        scan.truth.objects.len(),
        "{what}: object count"
    );
    for o in &scene.objects {
        let bad = o
            .indices
            .iter()
            .filter(|&&i| labels[i as usize] < 20)
            .count();
        assert_eq!(
            bad, 0,
            "{what}: object {} holds {bad} table/floor points",
            o.id
        );
    }
    for t in &scan.truth.objects {
        let owner = scene
            .objects
            .iter()
            .max_by_key(|o| {
                o.indices
                    .iter()
                    .filter(|&&i| labels[i as usize] == t.label)
                    .count()
            })
            .unwrap();
        let purity = owner
            .indices
            .iter()
            .filter(|&&i| labels[i as usize] == t.label)
            .count() as f64
            / owner.indices.len() as f64;
        assert!(
            purity > min_purity,
            "{what}: {} {} cluster purity {purity:.3}",
            t.kind,
            t.id
        );
        let err = (owner.centroid - Point3::from(t.visible_centroid)).norm();
        assert!(
            err < 0.015,
            "{what}: {} {} centroid {:.1} mm from the visible centroid",
            t.kind,
            t.id,
            err * 1000.0
        );
    }
}

#[test]
fn builtin_scenes_match_ground_truth_over_seeds() {
    for name in primgrasp_synth::BUILTIN_NAMES {
        let spec = SceneSpec::builtin(name).unwrap();
        for seed in 0..3 {
            let scan = render(&spec, seed).unwrap();
            let scene = segment_scan(&scan);
            check(&scan, &scene, &format!("{name} seed {seed}"));
            // The plane is the table top, z = 0, within noise.
            assert!(
                scene.plane.normal.z > 0.999 && scene.plane.d.abs() < 0.003,
                "{name}: plane {:?}",
                scene.plane
            );
        }
    }
}

#[test]
fn without_a_camera_pose_the_estimated_frame_is_level_and_objects_agree() {
    let scan = render(&SceneSpec::builtin("primitives").unwrap(), 5).unwrap();
    let given = segment_scan(&scan);
    let est = segment(&scan.cloud, None, &SegmentParams::default()).unwrap();
    assert!(est.frame_estimated);
    // The estimated z is base z (the table is level in the base frame) within 0.5°.
    let z_est_in_base = scan.base_from_camera.rotation
        * (est.base_from_camera.rotation.inverse() * nalgebra::Vector3::z());
    assert!(z_est_in_base.angle(&nalgebra::Vector3::z()).to_degrees() < 0.5);
    // The same objects either way (the two RANSAC runs end on planes a fraction of a millimetre
    // apart, so a few points at the band's edge may differ), at the same heights within 3 mm.
    assert_eq!(given.objects.len(), est.objects.len());
    for (g, e) in given.objects.iter().zip(&est.objects) {
        let a: std::collections::HashSet<u32> = g.indices.iter().copied().collect();
        let inter = e.indices.iter().filter(|i| a.contains(i)).count();
        let iou = inter as f64 / (g.indices.len() + e.indices.len() - inter) as f64;
        assert!(iou > 0.99, "object {}: IoU {iou:.4}", g.id);
        assert!((g.centroid.z - e.centroid.z).abs() < 0.003);
    }
}

#[test]
fn objects_near_and_far_and_lying() {
    let spec = SceneSpec {
        objects: vec![
            ObjectSpec::Sphere {
                position: [0.25, 0.25],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.03,
            },
            ObjectSpec::Cylinder {
                position: [0.75, -0.25],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.04,
                height: 0.2,
                lying: false,
                yaw_deg: 0.0,
            },
            ObjectSpec::Cylinder {
                position: [0.6, 0.3],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.035,
                height: 0.15,
                lying: true,
                yaw_deg: 10.0,
            },
            ObjectSpec::Box {
                position: [0.3, -0.3],
                elevation: 0.0,
                mass: None,
                rgb: None,
                size: [0.1, 0.07, 0.05],
                yaw_deg: 45.0,
            },
            ObjectSpec::Mug {
                position: [0.55, 0.0],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.04,
                height: 0.1,
                handle: true,
                yaw_deg: 200.0,
            },
        ],
        ..SceneSpec::default()
    };
    for seed in [11, 12] {
        let scan = render(&spec, seed).unwrap();
        let scene = segment_scan(&scan);
        check(&scan, &scene, &format!("mixed seed {seed}"));
    }
}

#[test]
fn ycb_meshes_from_shared_segment_as_single_objects() {
    let Some(shared) = shared_dir() else {
        crate::common::skip_without_shared("the YCB mesh scans");
        return;
    };
    let m = shared.join("data/meshes");
    let mut spec = SceneSpec::default();
    for (i, (name, class)) in [
        ("tomato_soup_can", "cylinder"),
        ("cracker_box", "box"),
        ("tennis_ball", "sphere"),
        ("mug", "cylinder"),
    ]
    .iter()
    .enumerate()
    {
        spec.objects.push(ObjectSpec::Mesh {
            position: [0.35 + 0.12 * (i % 2) as f64, -0.3 + 0.2 * i as f64],
            elevation: 0.0,
            mass: None,
            rgb: None,
            path: m.join(name).join("textured.obj"),
            scale: 1.0,
            yaw_deg: 30.0 * i as f64,
            class: class.to_string(),
        });
    }
    let scan = render(&spec, 3).unwrap();
    let scene = segment_scan(&scan);
    check(&scan, &scene, "ycb");
}

#[test]
fn same_seed_same_scan_and_same_segmentation() {
    let spec = SceneSpec::builtin("default").unwrap();
    let a = render(&spec, 9).unwrap();
    let b = render(&spec, 9).unwrap();
    let pa =
        primgrasp_cloud::pcd::write_pcd_bytes(&a.cloud, primgrasp_cloud::pcd::DataFormat::Binary);
    let pb =
        primgrasp_cloud::pcd::write_pcd_bytes(&b.cloud, primgrasp_cloud::pcd::DataFormat::Binary);
    assert_eq!(pa, pb, "bit-identical scans");
    let sa = segment(
        &a.cloud,
        Some(&a.base_from_camera),
        &SegmentParams::default(),
    )
    .unwrap();
    let sb = segment(
        &b.cloud,
        Some(&b.base_from_camera),
        &SegmentParams::default(),
    )
    .unwrap();
    assert_eq!(sa.plane, sb.plane);
    for (x, y) in sa.objects.iter().zip(&sb.objects) {
        assert_eq!(x.indices, y.indices);
        assert_eq!(x.points, y.points);
    }
}

#[test]
fn no_table_and_empty_clouds_are_clear_errors() {
    // 20 000 points uniform in a cube: no plane holds 1000 of them.
    let mut pts = Vec::new();
    let mut s = 1u64;
    let mut r = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    for _ in 0..20_000 {
        pts.push([r() - 0.5, r() - 0.5, 0.6 + r()]);
    }
    let e = segment(&Cloud::from_points(pts), None, &SegmentParams::default()).unwrap_err();
    assert!(matches!(e, SegmentError::NoPlane { .. }), "{e}");
    assert!(e.to_string().contains("fewer than 1000"), "{e}");
    let e = segment(
        &Cloud::from_points(vec![[f32::NAN; 3]; 10]),
        None,
        &SegmentParams::default(),
    )
    .unwrap_err();
    assert_eq!(e.to_string(), "no points to segment: 0 finite points, none with camera depth in [0.4, 1.6] m (set the depth range, or check the cloud's units are metres)");
    // A cloud in millimetres: everything is "too far".
    let scan = render(&SceneSpec::builtin("default").unwrap(), 0).unwrap();
    let mm: Vec<[f32; 3]> = scan
        .cloud
        .points
        .iter()
        .map(|p| [p[0] * 1000.0, p[1] * 1000.0, p[2] * 1000.0])
        .collect();
    let e = segment(
        &Cloud {
            points: mm,
            ..scan.cloud.clone()
        },
        None,
        &SegmentParams::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("units are metres"), "{e}");
}

#[test]
fn an_empty_table_is_no_objects_and_a_tilted_plane_is_no_plane() {
    let mut spec = SceneSpec::default();
    spec.objects.clear();
    let scan = render(&spec, 0).unwrap();
    let e = segment(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &SegmentParams::default(),
    )
    .unwrap_err();
    assert!(matches!(e, SegmentError::NoObjects { .. }), "{e}");
    // Claim the camera is rolled 90°: the table is then a wall in the base frame.
    let tilted =
        nalgebra::Isometry3::rotation(nalgebra::Vector3::x() * std::f64::consts::FRAC_PI_2)
            * scan.base_from_camera;
    let e = segment(&scan.cloud, Some(&tilted), &SegmentParams::default()).unwrap_err();
    assert!(e.to_string().contains("tilted more than 15°"), "{e}");
}

/// `scenes/stacked.toml`: a can on a flat box and a can on a tin, each pair one Euclidean
/// cluster. The stack split gives the four objects (purity > 0.97, centroids within 1.5 cm), over
/// seeds; detection fits each can standing upright with its true radius (3 mm)
/// and calls the flat box a box; without the stack and concave splits there are two objects.
#[test]
fn stacked_objects_are_split_at_the_lower_one_s_top() {
    use primgrasp_shape::classify::Primitive;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/stacked.toml");
    let spec = SceneSpec::read(&path).unwrap();
    for seed in 0..3 {
        let scan = render(&spec, seed).unwrap();
        let scene = segment_scan(&scan);
        // The split is made on 5 mm voxels: a few of the lower object's points at the junction
        // go with the upper one.
        check_with(&scan, &scene, &format!("stacked seed {seed}"), 0.97);
        let (scene, det, _) =
            primgrasp::pipeline::detect_scan(&scan, &primgrasp_grasp::Gripper::MICO).unwrap();
        let labels = scan.cloud.label.as_ref().unwrap();
        for t in &scan.truth.objects {
            let k = (0..scene.objects.len())
                .max_by_key(|&k| {
                    scene.objects[k]
                        .indices
                        .iter()
                        .filter(|&&i| labels[i as usize] == t.label)
                        .count()
                })
                .unwrap();
            let (s, _) = det[k].as_ref().unwrap();
            match (t.primitive.as_str(), &s.primitive) {
                ("box", Primitive::Box { .. }) => {}
                (
                    "cylinder",
                    Primitive::Cylinder {
                        cylinder, upright, ..
                    },
                ) => {
                    let r = t.radius.unwrap();
                    assert!(*upright, "seed {seed}: object {} not upright", t.id);
                    assert!(
                        (cylinder.radius - r).abs() < 0.003,
                        "seed {seed}: object {} radius {} vs {r}",
                        t.id,
                        cylinder.radius
                    );
                }
                (want, got) => panic!("seed {seed}: object {} is a {want}, got {got:?}", t.id),
            }
        }
        let whole = SegmentParams {
            split_stacked: None,
            split_concave: None,
            ..SegmentParams::default()
        };
        let paper = segment(&scan.cloud, Some(&scan.base_from_camera), &whole).unwrap();
        assert_eq!(paper.objects.len(), 2, "seed {seed}: without the splits");
        // The concave split alone also separates each can from what it stands on: the can's
        // side meets the lower object's top in a concave crease.
        let concave_only = SegmentParams {
            split_stacked: None,
            ..SegmentParams::default()
        };
        let c = segment(&scan.cloud, Some(&scan.base_from_camera), &concave_only).unwrap();
        assert_eq!(c.objects.len(), 4, "seed {seed}: the concave split alone");
    }
}

#[test]
fn detection_is_the_same_on_one_thread_and_on_many() {
    // Segmentation filters its clusters, and detection analyses its objects, one task per
    // cluster or object (rayon): the result must not depend on how many threads run them. The
    // eight-object clutter scene has touching objects that both splits part.
    use crate::common;
    let dir = common::temp_dir("threads");
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/clutter/eight_objects.toml"
    );
    let (pcd, t) = common::synth(&dir, &[scene, "--seed", "3"]);
    let pose = common::pose_arg(&t);
    let detect = |threads: &str| {
        let mut v = common::run_json(
            common::bin()
                .env("RAYON_NUM_THREADS", threads)
                .arg("detect")
                .arg(&pcd)
                .arg(format!("--camera-pose={pose}"))
                .args(["--json", "--quiet"]),
        );
        v.as_object_mut().unwrap().remove("timings_ms");
        v
    };
    let one = detect("1");
    assert!(one["objects"].as_array().unwrap().len() >= 6, "{one}");
    for n in ["2", "5"] {
        assert_eq!(detect(n), one, "{n} threads");
    }
}
