//! Shape primitives and grasps (paper §IV) against ground truth.
use crate::common::{bin, run_json, shared_cloud};
use nalgebra::{Point3, Quaternion, UnitQuaternion, Vector3};
use primgrasp::pipeline::detect;
use primgrasp_grasp::{GraspKind, Gripper};
use primgrasp_segment::SegmentParams;
use primgrasp_shape::classify::{Primitive, ShapeParams};
use primgrasp_shape::variation::PrimitiveKind;
use primgrasp_synth::{render, ObjectSpec, SceneSpec};

/// `detect` at the default parameters, in the estimated frame (a real cloud's).
fn detect_defaults(
    c: &primgrasp_cloud::Cloud,
) -> (
    primgrasp_segment::TableScene,
    Vec<primgrasp::report::Detection>,
    f64,
) {
    detect(
        c,
        None,
        &SegmentParams::default(),
        &ShapeParams::default(),
        &Gripper::MICO,
    )
    .unwrap()
}

/// The detected object most of whose points carry the true object's `label`, if any.
fn object_of(scene: &primgrasp_segment::TableScene, labels: &[u32], label: u32) -> Option<usize> {
    scene.objects.iter().position(|o| {
        2 * o
            .indices
            .iter()
            .filter(|&&i| labels[i as usize] == label)
            .count()
            > o.indices.len()
    })
}

fn truth_rotation(v: &[f64; 7]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(v[6], v[3], v[4], v[5]))
}

#[test]
fn fits_recover_true_parameters_under_kinect_noise() {
    let spec = SceneSpec {
        objects: vec![
            ObjectSpec::Sphere {
                position: [0.40, 0.22],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.04,
            },
            ObjectSpec::Cylinder {
                position: [0.50, 0.05],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.035,
                height: 0.13,
                lying: false,
                yaw_deg: 0.0,
            },
            ObjectSpec::Cylinder {
                position: [0.38, -0.12],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.03,
                height: 0.14,
                lying: true,
                yaw_deg: 70.0,
            },
        ],
        ..SceneSpec::default()
    };
    for seed in 0..3 {
        let scan = render(&spec, seed).unwrap();
        let labels = scan.cloud.label.clone().unwrap();
        let (scene, det, _) = detect(
            &scan.cloud,
            Some(&scan.base_from_camera),
            &SegmentParams::default(),
            &ShapeParams::default(),
            &Gripper::MICO,
        )
        .unwrap();
        for t in &scan.truth.objects {
            let k = object_of(&scene, &labels, t.label).unwrap();
            let (shape, _) = det[k].as_ref().unwrap();
            let r = t.radius.unwrap();
            match &shape.primitive {
                Primitive::Sphere(s) => {
                    assert_eq!(t.primitive, "sphere");
                    assert!(
                        (s.radius - r).abs() < 0.003,
                        "seed {seed}: sphere radius {:.4} vs {r}",
                        s.radius
                    );
                }
                Primitive::Cylinder { cylinder, .. } => {
                    assert_eq!(t.primitive, "cylinder");
                    assert!(
                        (cylinder.radius - r).abs() < 0.003,
                        "seed {seed}: cylinder radius {:.4} vs {r}",
                        cylinder.radius
                    );
                    let axis = truth_rotation(&t.base_from_object) * Vector3::z();
                    let ang = cylinder
                        .axis
                        .angle(&axis)
                        .min(cylinder.axis.angle(&-axis))
                        .to_degrees();
                    assert!(
                        ang < 3.0,
                        "seed {seed}: cylinder (lying {}) axis {ang:.2}° off",
                        t.lying
                    );
                }
                Primitive::Box { .. } => {
                    panic!("seed {seed}: {} {} classified as a box", t.kind, t.id)
                }
            }
        }
    }
}

#[test]
fn the_side_grasp_of_a_mug_is_opposite_its_handle() {
    for yaw in [0.0, 60.0, 135.0, 200.0, 290.0] {
        let spec = SceneSpec {
            objects: vec![ObjectSpec::Mug {
                position: [0.45, 0.0],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius: 0.04,
                height: 0.10,
                handle: true,
                yaw_deg: yaw,
            }],
            ..SceneSpec::default()
        };
        let scan = render(&spec, 2).unwrap();
        let handle = Vector3::from(scan.truth.objects[0].handle_direction.unwrap());
        let (_, det, _) = detect(
            &scan.cloud,
            Some(&scan.base_from_camera),
            &SegmentParams::default(),
            &ShapeParams::default(),
            &Gripper::MICO,
        )
        .unwrap();
        let (shape, grasps) = det[0].as_ref().unwrap();
        assert_eq!(shape.kind, PrimitiveKind::Cylinder, "yaw {yaw}");
        let Primitive::Cylinder { centroid, .. } = &shape.primitive else {
            unreachable!()
        };
        // A handle seen edge-on from the camera may hide behind the body; where it is visible it
        // must be found, and the side grasp must then be on the far side of it.
        let side = grasps.iter().find(|g| g.kind == GraspKind::Side).unwrap();
        let to_grasp = (side.g_p - centroid).xy().normalize();
        let cos = to_grasp.dot(&handle.xy().normalize());
        if side.label == "side-opposite-handle" {
            assert!(cos < -0.9, "yaw {yaw}: grasp at cos {cos:.2} to the handle");
        } else {
            // The handle points away from the camera (behind the mug): not visible.
            let view = (Point3::new(0.45, 0.0, 0.05)
                - Point3::from(scan.base_from_camera.translation.vector))
            .xy()
            .normalize();
            assert!(
                handle.xy().normalize().dot(&view) > 0.5,
                "yaw {yaw}: a visible handle was missed"
            );
        }
    }
}

#[test]
fn a_bowl_is_fitted_standing_and_pinched_with_the_whole_pad_below_its_rim() {
    // A bowl's curved wall fits a wide cylinder tilted 11-71° as well as a standing one; the
    // resting-pose prior stands it up, so the pinch closes on the rim nearest the robot (it
    // closed 5 cm above the rim, on air, before). The 7 cm bowls at seeds 2 and 38 fit at
    // 10.8° and 11.5°, inside the 25° the prior let through until 2026-12-24.
    for (seed, x, y, radius, height) in [
        (1, 0.46, -0.02, 0.08, 0.06),
        (2, 0.44, 0.05, 0.08, 0.06),
        (3, 0.50, -0.06, 0.08, 0.06),
        (2, 0.515, 0.072, 0.07, 0.05),
        (38, 0.477, -0.011, 0.07, 0.05),
    ] {
        let spec = SceneSpec {
            objects: vec![ObjectSpec::Bowl {
                position: [x, y],
                elevation: 0.0,
                mass: None,
                rgb: None,
                radius,
                height,
            }],
            ..SceneSpec::default()
        };
        let scan = render(&spec, seed).unwrap();
        let (_, det, _) = detect(
            &scan.cloud,
            Some(&scan.base_from_camera),
            &SegmentParams::default(),
            &ShapeParams::default(),
            &Gripper::MICO,
        )
        .unwrap();
        let (shape, grasps) = det[0].as_ref().unwrap();
        let Primitive::Cylinder {
            cylinder, upright, ..
        } = &shape.primitive
        else {
            panic!("seed {seed}: the bowl is a {:?}", shape.kind)
        };
        assert!(
            *upright && cylinder.axis.z > 0.999,
            "seed {seed}: axis {:?}",
            cylinder.axis
        );
        assert!(
            (cylinder.radius - radius).abs() < 0.01,
            "seed {seed}: radius {:.3}",
            cylinder.radius
        );
        let pinch = grasps.iter().find(|g| g.label == "pinch-rim").unwrap();
        // On the rim: its radius from the bowl's axis, toward the robot, within 1 cm; the
        // fingertips the pads' flat length below the rim's top as detected (the whole pad on
        // the wall), or as far as the wall's visible extent leaves 1 cm (2.4 cm at seed 2), and
        // 1.5-3.5 cm below the true rim (the pads' 1.5 cm held the 0.3 kg bowl in no view of
        // `eval grasps`).
        let from_axis = (pinch.g_p.xy().coords - nalgebra::Vector2::new(x, y)).norm();
        assert!(
            (from_axis - radius).abs() < 0.01,
            "seed {seed}: {from_axis:.3} m from the axis"
        );
        let past = pinch.g_p.z - pinch.g_p_prime.z;
        assert!(
            (0.02..primgrasp_grasp::PINCH_DEPTH + 1e-9).contains(&past),
            "seed {seed}: fingertips {:.1} mm past g_p",
            past * 1e3
        );
        let below = height - pinch.g_p_prime.z;
        assert!(
            (0.015..0.035).contains(&below),
            "seed {seed}: fingertips {:.1} mm below the rim",
            below * 1e3
        );
        // g_p is the rim's top, within the noise: the middle of the wall's visible extent plus
        // half of it, 4.5-5.1 mm high here (the highest of the rim's noisy points). From the
        // paper's c_c, the inliers' mean, which a bowl's wall crowds up toward the rim,
        // c_c + c_h/2 came out 10 mm high (seed 1).
        assert!(
            (pinch.g_p.z - height).abs() < 0.006,
            "seed {seed}: the rim's top at {:.1} mm, not {:.1} mm",
            pinch.g_p.z * 1e3,
            height * 1e3
        );
    }
}

#[test]
fn grasp_geometry_follows_tables_two_to_four() {
    let spec = SceneSpec::builtin("default").unwrap();
    let scan = render(&spec, 1).unwrap();
    let g = Gripper::MICO;
    let (scene, det, _) = detect(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &SegmentParams::default(),
        &ShapeParams::default(),
        &g,
    )
    .unwrap();
    for (o, d) in scene.objects.iter().zip(&det) {
        let (shape, grasps) = d.as_ref().unwrap();
        assert!(!grasps.is_empty(), "object {} has grasps", o.id);
        for gr in grasps {
            let r = gr.base_from_tool.rotation;
            let (x, z) = (r * Vector3::x(), r * Vector3::z());
            // g1, g2 are Ω apart along the closing axis, centred on g'_p.
            assert!(((gr.g1 - gr.g2).norm() - g.opening).abs() < 1e-9);
            assert!((gr.g1 - gr.g2).normalize().dot(&x) > 0.999999);
            // The tool origin is as far behind g'_p along the approach as the fingertips stand
            // when they meet an object this wide (pad_depth, less for splayed fingers).
            assert!(
                (gr.base_from_tool.translation.vector + z * g.tip_depth(gr.width)
                    - gr.g_p_prime.coords)
                    .norm()
                    < 1e-9
            );
            assert!(g.tip_depth(gr.width) <= g.pad_depth);
            match gr.kind {
                GraspKind::Top | GraspKind::Pinch => {
                    assert!(z.z < -0.999, "{:?} approaches from above", gr.kind)
                }
                GraspKind::Side => assert!(z.z.abs() < 0.2, "side approach is horizontal: {z}"),
            }
        }
        if let Primitive::Sphere(s) = &shape.primitive {
            let side = grasps.iter().find(|g| g.kind == GraspKind::Side).unwrap();
            let yhat = primgrasp_grasp::toward_robot(&s.center);
            assert!(
                (side.g_p - (s.center + yhat * s.radius)).norm() < 1e-9,
                "Table II side g_p"
            );
        }
    }
}

#[test]
fn eval_primitives_reaches_97_percent_with_fit_quality() {
    let entries = primgrasp::eval::catalogue();
    let trials = primgrasp::eval::run_primitives(
        &entries,
        1,
        1,
        &ShapeParams::default(),
        std::path::Path::new("."),
        |_, _| {},
    );
    let (table, acc) = primgrasp::eval::table_v(&entries, &trials);
    assert_eq!(trials.len(), 158);
    assert!(acc >= 97.0, "accuracy {acc:.1} %\n{table}");
}

#[test]
fn learn33_mugs_show_no_handle_and_are_grasped_from_the_camera_side() {
    // Both mugs' handles face away from the camera in this frame (checked on the RGB image):
    // no protrusion may be invented, and the side grasp, toward the robot (the estimated
    // frame's foot point, below the camera), is on the side away from the hidden handle.
    let Some(p) = shared_cloud("learn33.pcd") else {
        return;
    };
    let c = primgrasp_cloud::io::read_cloud(&p).unwrap();
    let (scene, det, _) = detect_defaults(&c);
    let cam = Point3::from(scene.base_from_camera.translation.vector);
    // The mugs: the two objects under 10 cm across (the bowl, pot and tin are 16-19 cm).
    let mugs: Vec<usize> = scene
        .objects
        .iter()
        .filter(|o| o.bounds.half_extents.x.max(o.bounds.half_extents.y) < 0.05)
        .map(|o| o.id)
        .collect();
    assert_eq!(mugs.len(), 2, "{mugs:?}");
    for id in mugs {
        let (shape, grasps) = det[id].as_ref().unwrap();
        let Primitive::Cylinder {
            centroid,
            protrusion,
            cylinder,
            ..
        } = &shape.primitive
        else {
            panic!("mug {id} is a {:?}", shape.kind)
        };
        assert!(protrusion.is_none(), "mug {id}: no visible handle");
        assert!(
            (cylinder.radius - 0.037).abs() < 0.005,
            "mug {id}: radius {}",
            cylinder.radius
        );
        let side = grasps.iter().find(|g| g.label == "side").unwrap();
        assert!(
            (side.g_p - centroid).xy().dot(&(cam - centroid).xy()) > 0.0,
            "mug {id}: grasped from the camera side"
        );
    }
}

#[test]
fn pcl_mug_cylinder_matches_pcl_and_its_handle_is_found() {
    let Some(p) = shared_cloud("table_scene_mug_stereo_textured.pcd") else {
        return;
    };
    let c = primgrasp_cloud::io::read_cloud(&p).unwrap();
    let (scene, det, _) = detect_defaults(&c);
    let (shape, grasps) = det[0].as_ref().unwrap();
    let Primitive::Cylinder {
        cylinder,
        centroid,
        protrusion,
        ..
    } = &shape.primitive
    else {
        panic!("the mug is a {:?}", shape.kind)
    };
    // PCL's tutorial: radius 0.0396 m.
    assert!(
        (cylinder.radius - 0.0396).abs() < 0.005,
        "radius {}",
        cylinder.radius
    );
    // Axis, camera frame: within 5° of PCL 1.13's fit of this cloud (the anchor's default run:
    // (0.045, −0.823, −0.567)) and of the table normal. The tutorial's printed axis
    // (0.205, −0.722, −0.661) is 14° from its own table normal; PCL 1.13 is 12° from it too.
    let axis_cam = scene.base_from_camera.rotation.inverse() * cylinder.axis;
    let pcl = Vector3::new(0.045, -0.823, -0.567).normalize();
    let ang = axis_cam.angle(&pcl).min(axis_cam.angle(&-pcl)).to_degrees();
    assert!(ang < 5.0, "axis {axis_cam} is {ang:.1}° from PCL 1.13's");
    assert!(
        cylinder.axis.angle(&Vector3::z()).to_degrees() < 5.0,
        "upright"
    );
    let handle = protrusion.expect("the mug's handle is found");
    let side = grasps
        .iter()
        .find(|g| g.label == "side-opposite-handle")
        .expect("a side grasp opposite the handle");
    assert!(
        (side.g_p - centroid)
            .xy()
            .normalize()
            .dot(&(handle.centroid - centroid).xy().normalize())
            < -0.9
    );
}

#[test]
fn detect_json_extends_segment_json() {
    let dir = crate::common::temp_dir("cli-detect");
    let pcd = dir.join("scan.pcd");
    let out = bin()
        .args(["synth", "--builtin", "primitives", "--seed", "4", "--out"])
        .arg(&pcd)
        .output()
        .unwrap();
    assert!(out.status.success());
    let pose = String::from_utf8_lossy(&out.stdout)
        .lines()
        .last()
        .unwrap()
        .trim_start_matches("camera pose: --camera-pose ")
        .to_string();
    let j = run_json(
        bin()
            .arg("detect")
            .arg(&pcd)
            .args(["--camera-pose", &pose, "--json"]),
    );
    assert!(j["support_plane"]["normal"].is_array());
    let objects = j["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 4);
    let mut kinds: Vec<&str> = objects
        .iter()
        .map(|o| o["primitive"].as_str().unwrap())
        .collect();
    kinds.sort();
    assert_eq!(kinds, ["box", "cylinder", "cylinder", "sphere"]);
    for o in objects {
        assert!(o["delta"].is_number() && o["fit"].is_object());
        for g in o["grasps"].as_array().unwrap() {
            assert!(["top", "side", "pinch"].contains(&g["kind"].as_str().unwrap()));
            let q: Vec<f64> = g["orientation_xyzw"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert!((q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9);
            assert_eq!(g["pose"].as_array().unwrap().len(), 4);
            assert_eq!(g["position"][0], g["pose"][0][3]);
        }
    }
    assert!(j["timings_ms"]["detection"].is_number());
}

/// mOSD objects and the primitive detection gives them at the default settings, by scene and
/// cluster size (the clusters' order is largest first). `Some(kind)` is asserted; the comments
/// say which are wrong and why.
#[test]
fn mosd_primitives_pinned() {
    use PrimitiveKind::{Box as B, Cylinder as C};
    let want: &[(&str, &[PrimitiveKind])] = &[
        // Boxes subset: both boxes are boxes.
        ("learn10.pcd", &[B, B]),
        // Stacked-boxes subset: the box standing on the flat box, split off by the stack split,
        // and the flat box are boxes.
        ("test18.pcd", &[B, B]),
        // Cylindric subset. learn33: the bowl (0), the pot (1) and the tin (2; seen in two
        // pieces, joined by `primgrasp_segment::join`: their rims lie on one circle) are
        // cylinders wider than Ω/2 and get pinch grasps; the mugs (3, 4), whose handles face
        // away from the camera, are cylinders. The bowl and the tins are cylinders because the
        // cylinder's caps are lid planes (`fit::lid_plane`): a square cap at the side's last
        // inlier left their flat rim, recessed or embossed lid outside ε.
        ("learn33.pcd", &[C, C, C, C, C]),
        // learn44: the cookie tin (0, r 0.097 m), the Pringles can and the mug.
        ("learn44.pcd", &[C, C, C]),
        // test31: the tin (0); the Pringles can standing on it (1), split off by the stack split;
        // the jar (2).
        ("test31.pcd", &[C, C, C]),
        // test38: the tin standing on its rim (0) and the can lying in front of it (2) touch and
        // are one cluster; no one model explains it (best inlier ratio 0.66), a cylinder and
        // another cylinder do, so detection splits it (`primgrasp_shape::split`); the jar (1).
        ("test38.pcd", &[C, C, C]),
    ];
    for (name, kinds) in want {
        let Some(p) = shared_cloud(name) else { return };
        let c = primgrasp_cloud::io::read_cloud(&p).unwrap();
        let (_, det, _) = detect_defaults(&c);
        let got: Vec<Option<PrimitiveKind>> = det
            .iter()
            .map(|d| d.as_ref().ok().map(|(s, _)| s.kind))
            .collect();
        let want: Vec<Option<PrimitiveKind>> = kinds.iter().map(|k| Some(*k)).collect();
        assert_eq!(got, want, "{name}");
    }
}

/// test38's can lying against the tin standing on its rim: one cluster, two objects after
/// detection's split, each matching its mOSD label with IoU ≥ 0.75 and each a lateral cylinder
/// (axes within 15° of horizontal), the tin's radius above the can's.
#[test]
fn touching_objects_in_test38_are_split_into_their_labels() {
    let Some(p) = shared_cloud("test38.pcd") else {
        return;
    };
    let c = primgrasp_cloud::io::read_cloud(&p).unwrap();
    let labels = c.label.clone().unwrap();
    let (scene, det, _) = detect_defaults(&c);
    let iou = |o: &primgrasp_segment::ObjectCloud, l: u32| {
        let truth = labels.iter().filter(|&&x| x / 10 == l).count();
        let inter = o
            .indices
            .iter()
            .filter(|&&i| labels[i as usize] / 10 == l)
            .count();
        inter as f64 / (o.indices.len() + truth - inter) as f64
    };
    let mut radii = Vec::new();
    for l in [2, 3] {
        let (k, best) = scene
            .objects
            .iter()
            .enumerate()
            .map(|(k, o)| (k, iou(o, l)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(best >= 0.75, "label {l}: best IoU {best:.2}");
        let (s, _) = det[k].as_ref().unwrap();
        let primgrasp_shape::classify::Primitive::Cylinder {
            cylinder, upright, ..
        } = &s.primitive
        else {
            panic!("label {l}: {:?}", s.kind)
        };
        assert!(
            !upright && cylinder.axis.z.abs() < 15f64.to_radians().sin(),
            "label {l}: axis {}",
            cylinder.axis
        );
        radii.push(cylinder.radius);
    }
    // Label 2 is the can (about 0.11 m high), label 3 the tin (about 0.2 m).
    assert!(
        radii[0] < radii[1],
        "can r {} vs tin r {}",
        radii[0],
        radii[1]
    );
    // Without the split, the paper's pipeline keeps them one object.
    let (scene, _, _) = detect(
        &c,
        None,
        &SegmentParams::default(),
        &ShapeParams {
            split_touching: None,
            ..ShapeParams::default()
        },
        &Gripper::MICO,
    )
    .unwrap();
    assert_eq!(scene.objects.len(), 2);
}

/// A detected box's axes are its faces', and its extents the box's: every box of the eval set,
/// standing and lying, at every yaw of the paper's poses, under Kinect noise, placed at the
/// middle of the table and 25 cm to its side (seen past a corner, where only the top and one or
/// two sides show).
///
/// The paper's principal axes of the points lean toward the faces the camera sees: a 13 × 9 cm
/// box 30 cm to the side came out 5.5° off its faces and 10.7 × 13.9 cm (`eval soak`, seed 5137),
/// and over these 128 views they were up to 7.8° off (48 views more than 2°) and 25 mm over.
/// Squared to the faces, they are within 2.1° and 10 mm (6 mm at the median: the points' range,
/// which range noise at the silhouette widens); ended at the visible side faces' planes as well,
/// within 6.9 mm (2.6 mm at the median).
#[test]
fn a_detected_box_is_squared_to_its_faces_and_spans_the_box() {
    use primgrasp::eval::{analytic_shape, catalogue, object, poses, Proto};
    let g = Gripper::MICO;
    let (mut views, mut worst_deg, mut worst_mm) = (0, 0.0f64, 0.0f64);
    for e in catalogue() {
        let Proto::Box(..) = e.proto else { continue };
        for pose in poses(&e) {
            for at in [[0.45, 0.0], [0.45, 0.25]] {
                let what = format!(
                    "{} (yaw {}°, lying: {}, at y = {})",
                    e.name, pose.yaw_deg, pose.lying, at[1]
                );
                let o = object(&e, pose, at, std::path::Path::new("."));
                let spec = SceneSpec {
                    objects: vec![o],
                    ..Default::default()
                };
                let scan = render(&spec, 11).unwrap();
                let (_, det, _) = primgrasp::pipeline::detect_scan(&scan, &g).unwrap();
                let t = &scan.truth.objects[0];
                let camera = Point3::from(scan.base_from_camera.translation.vector);
                let truth = analytic_shape(t, &camera).unwrap();
                let Some((shape, _)) = det
                    .iter()
                    .flatten()
                    .find(|(s, _)| s.kind == PrimitiveKind::Box)
                else {
                    // A thin bar or tube seen end-on may be a cylinder; the eval counts those.
                    continue;
                };
                let (
                    Primitive::Box { v0, extents, .. },
                    Primitive::Box {
                        v0: true_v0,
                        extents: true_extents,
                        ..
                    },
                ) = (&shape.primitive, &truth.primitive)
                else {
                    unreachable!()
                };
                // The angle between the two boxes' axes, modulo the quarter turn.
                let d = (v0.y.atan2(v0.x) - true_v0.y.atan2(true_v0.x)).to_degrees();
                let deg = (d.rem_euclid(90.0)).min(90.0 - d.rem_euclid(90.0));
                let mut a = [extents.x, extents.y];
                let mut b = [true_extents.x, true_extents.y];
                a.sort_by(f64::total_cmp);
                b.sort_by(f64::total_cmp);
                let mm = (a[0] - b[0]).abs().max((a[1] - b[1]).abs()) * 1e3;
                assert!(
                    deg <= 2.5,
                    "{what}: axes {deg:.1}° off the faces ({:.1} × {:.1} mm, the box {:.1} × {:.1})",
                    a[0] * 1e3,
                    a[1] * 1e3,
                    b[0] * 1e3,
                    b[1] * 1e3
                );
                assert!(
                    mm <= 8.0,
                    "{what}: {:.1} × {:.1} mm, the box {:.1} × {:.1}",
                    a[0] * 1e3,
                    a[1] * 1e3,
                    b[0] * 1e3,
                    b[1] * 1e3
                );
                worst_deg = worst_deg.max(deg);
                worst_mm = worst_mm.max(mm);
                views += 1;
            }
        }
    }
    assert!(views >= 80, "only {views} box views compared");
    eprintln!("{views} box views: axes within {worst_deg:.2}°, extents within {worst_mm:.1} mm");
}

/// A detected box is modelled where the box is, and the friction its grasps need agrees with
/// that of the same grasps on the ground-truth box: every box of the eval set, standing and
/// lying, seen square to the camera (yaw 0) under Kinect noise.
///
/// The points' mean, which the paper's b_c is, lies 1-6 cm toward the camera and up from the
/// box's middle (the visible faces); modelled there, the box's grasps needed infinite friction
/// (the Cereals, Cookies and Ritz boxes) where the true box needs 0.12-0.74.
#[test]
fn a_detected_box_is_modelled_where_the_box_is_and_needs_the_friction_the_true_box_needs() {
    use primgrasp::eval::{analytic_shape, catalogue, object, poses, Proto};
    let g = Gripper::MICO;
    let mut compared = 0;
    for e in catalogue() {
        let Proto::Box(..) = e.proto else { continue };
        for pose in poses(&e).into_iter().filter(|p| p.yaw_deg == 0.0) {
            let what = format!("{} (lying: {})", e.name, pose.lying);
            let o = object(&e, pose, [0.45, 0.0], std::path::Path::new("."));
            let spec = SceneSpec {
                objects: vec![o],
                ..Default::default()
            };
            let scan = render(&spec, 7).unwrap();
            let (_, det, _) = primgrasp::pipeline::detect_scan(&scan, &g).unwrap();
            let t = &scan.truth.objects[0];
            let camera = Point3::from(scan.base_from_camera.translation.vector);
            let truth = analytic_shape(t, &camera).unwrap();
            let true_grasps = primgrasp_grasp::grasps(&truth, &g);
            let v = &t.base_from_object;
            let (shape, grasps) = det
                .iter()
                .flatten()
                .find(|(s, _)| s.kind == PrimitiveKind::Box)
                .unwrap_or_else(|| panic!("{what}: no box detected"));
            let Primitive::Box {
                center, extents, ..
            } = &shape.primitive
            else {
                unreachable!()
            };
            let Primitive::Box {
                extents: true_extents,
                ..
            } = &truth.primitive
            else {
                unreachable!()
            };
            let off = center - Point3::new(v[0], v[1], v[2]);
            // The lowest centimetre is cut with the table (the prism's band), and the box that
            // stands on the table is taken down to it (`pipeline::rest_on_table`): within 4 mm
            // in height, where it had been 5-12 mm short.
            assert!(
                off.xy().norm() < 0.005 && off.z.abs() < 0.004,
                "{what}: middle {:.1?} mm off",
                (off * 1000.0).as_slice()
            );
            assert!(
                (extents.z - true_extents.z).abs() < 0.006,
                "{what}: {:.1} mm tall, the box {:.1}",
                extents.z * 1e3,
                true_extents.z * 1e3
            );
            // The top is the top face's plane, not the highest of its noisy points (which
            // stood 2-4 mm above it: a 5 cm box came out 5.4 cm tall).
            let (top, true_top) = (center.z + extents.z / 2.0, v[2] + true_extents.z / 2.0);
            assert!(
                (top - true_top).abs() < 0.0015,
                "{what}: top {:.1} mm, the box's {:.1}",
                top * 1e3,
                true_top * 1e3
            );
            for x in grasps {
                let Some(want) = true_grasps
                    .iter()
                    .find(|y| y.label == x.label)
                    .map(|y| y.mu_required)
                else {
                    continue;
                };
                if want > 1.0 {
                    // No household friction holds it; nor may the detected box's model say so.
                    assert!(
                        x.mu_required > 0.6,
                        "{what} {}: μ {:.3}, the true box's {want:.3}",
                        x.label,
                        x.mu_required
                    );
                    continue;
                }
                assert!(
                    (x.mu_required - want).abs() <= 0.05 + 0.35 * want,
                    "{what} {}: μ {:.3} against the true box's {want:.3}",
                    x.label,
                    x.mu_required
                );
                compared += 1;
            }
        }
    }
    assert!(compared >= 15, "only {compared} grasps compared");
}

#[test]
fn a_box_standing_on_the_table_reaches_it_and_a_box_on_a_box_does_not() {
    use primgrasp_cloud::geom::Plane;
    // The table 3 cm under the base, tilted 2° about x (an estimated frame is never exact).
    let tilt = 2f64.to_radians();
    let normal = nalgebra::Vector3::new(0.0, -tilt.sin(), tilt.cos());
    let at = Point3::new(0.45, 0.1, -0.03);
    let table = Plane {
        normal,
        d: -normal.dot(&at.coords),
    };
    let boxed = |bottom_above: f64| {
        // A 4 cm tall box whose points stop `bottom_above` over the table under (0.45, 0.1).
        let floor = at.z + bottom_above;
        primgrasp_shape::classify::Shape {
            kind: PrimitiveKind::Box,
            delta: 0.0,
            table_one: PrimitiveKind::Box,
            primitive: Primitive::Box {
                centroid: Point3::new(0.45, 0.1, floor + 0.02),
                center: Point3::new(0.45, 0.1, floor + 0.02),
                v0: nalgebra::Vector3::x(),
                v1: nalgebra::Vector3::y(),
                extents: nalgebra::Vector3::new(0.05, 0.1, 0.04),
                planes: Vec::new(),
            },
            scores: [None; 3],
            cylinder_fit: None,
        }
    };
    let height_min = primgrasp_segment::SegmentParams::default().height_min;
    // A flat box's top 1.5 cm up, under the middle of the box standing on it; and a point of
    // another object beside the box, not under it.
    let flat_box = [Point3::new(0.46, 0.12, at.z + 0.013)];
    let beside = [Point3::new(0.50, 0.1, at.z + 0.005)];
    for (above, others, reaches) in [
        (0.008, &beside, true),
        (0.012, &beside, true),
        (0.019, &beside, true),
        (0.05, &beside, false),
        (0.015, &flat_box, false),
    ] {
        let mut s = boxed(above);
        primgrasp::pipeline::rest_on_table(&mut s, &table, height_min, others.iter());
        let Primitive::Box {
            center, extents, ..
        } = s.primitive
        else {
            unreachable!()
        };
        let bottom = center - nalgebra::Vector3::z() * (extents.z / 2.0);
        let top = center.z + extents.z / 2.0;
        // The top stays where the points put it.
        assert!(
            (top - (at.z + above + 0.04)).abs() < 1e-12,
            "{above}: top {top}"
        );
        if reaches {
            let gap = table.signed_distance(&bottom) / normal.z;
            assert!(gap.abs() < 1e-12, "{above}: {gap} m over the table");
        } else {
            assert!((extents.z - 0.04).abs() < 1e-12, "{above}: {}", extents.z);
        }
    }
}

/// A cylinder lying on the table touches it (`pipeline::lie_on_table`): the catalogue's lying
/// cans (a soup can, a travel mug, the Coffeemate: radii 3.3, 4 and 4.5 cm) at four yaws, where
/// the soak draws them, under Kinect noise, and soak seed 25's soup can (fitted 2.6 cm, its axis
/// 3.8 cm up, before) come out within 1.5 mm of their radius with their axis one radius over the
/// table; with the prior turned off, seed 25's is more than 5 mm off. A can lying on a box is
/// not refitted to the table.
#[test]
fn a_lying_cylinder_touches_the_table_and_one_on_a_box_does_not() {
    let table = SceneSpec::default().table;
    let fitted = |spec: &SceneSpec, seed: u64, lie: bool| {
        let scan = render(spec, seed).unwrap();
        let (scene, det, _) = detect(
            &scan.cloud,
            Some(&scan.base_from_camera),
            &SegmentParams::default(),
            &ShapeParams {
                lie_on_table: lie,
                ..ShapeParams::default()
            },
            &Gripper::MICO,
        )
        .unwrap();
        let labels = scan.cloud.label.clone().unwrap();
        let of = |t: &primgrasp_synth::ObjectTruth| {
            object_of(&scene, &labels, t.label)
                .and_then(|k| det[k].as_ref().ok())
                .map(|(s, _)| s.primitive.clone())
        };
        scan.truth.objects.iter().map(of).collect::<Vec<_>>()
    };
    let (mut worst_on, mut worst_off) = (0.0f64, 0.0f64);
    for (r, len) in [(0.033, 0.10), (0.04, 0.16), (0.045, 0.15)] {
        for yaw in [0.0, 45.0, 90.0, -45.0] {
            let spec = SceneSpec {
                objects: vec![ObjectSpec::Cylinder {
                    position: [0.5, 0.22],
                    elevation: 0.0,
                    mass: None,
                    rgb: None,
                    radius: r,
                    height: len,
                    lying: true,
                    yaw_deg: yaw,
                }],
                ..SceneSpec::default()
            };
            for seed in 0..2 {
                for lie in [true, false] {
                    let Some(Primitive::Cylinder { cylinder, .. }) = &fitted(&spec, seed, lie)[0]
                    else {
                        panic!("r {r} yaw {yaw} seed {seed}: no cylinder");
                    };
                    let err = (cylinder.radius - r)
                        .abs()
                        .max((cylinder.point.z - table.top_z - r).abs());
                    if lie {
                        worst_on = worst_on.max(err);
                        assert!(
                            err < 0.0015,
                            "r {r} yaw {yaw} seed {seed}: radius {:.4}, axis {:.4} over the table",
                            cylinder.radius,
                            cylinder.point.z - table.top_z
                        );
                        // Level with the table as estimated (within a few hundredths of a
                        // degree of the true one).
                        assert!(cylinder.axis.z.abs() < 1e-3, "{:?}", cylinder.axis);
                    } else {
                        worst_off = worst_off.max(err);
                    }
                }
            }
        }
    }
    // Soak seed 25, as `eval soak --save-misses` wrote it: the table 5.1 cm under the base, the
    // can at yaw 45° to the side, 1 % dropout and grazing rays lost.
    let soak = SceneSpec::from_toml(
        r#"
[camera]
position = [-0.3, 0.0, 0.699095943302293]
look_at = [0.45, 0.0, -0.05090405669770707]
[table]
center = [0.45, 0.0]
size = [1.0, 1.4]
thickness = 0.04
top_z = -0.05090405669770707
floor_z = -0.75
[noise]
kinect = true
dropout = 0.01
grazing_deg = 80.0
[[objects]]
kind = "cylinder"
position = [0.5296791961682842, 0.2550330499769902]
mass = 0.35
radius = 0.033
height = 0.1
lying = true
yaw_deg = 45.0
"#,
        "soak seed 25",
        std::path::Path::new("."),
    )
    .unwrap();
    let top = soak.table.top_z;
    for (lie, within) in [(true, 0.0015), (false, f64::INFINITY)] {
        let Some(Primitive::Cylinder { cylinder, .. }) =
            &fitted(&soak, 2707790271083667986, lie)[0]
        else {
            panic!("soak seed 25: no cylinder");
        };
        let err = (cylinder.radius - 0.033)
            .abs()
            .max((cylinder.point.z - top - 0.033).abs());
        assert!(err < within, "soak seed 25: radius {:.4}", cylinder.radius);
        if lie {
            worst_on = worst_on.max(err);
        } else {
            worst_off = worst_off.max(err);
        }
    }
    println!("worst radius or axis height error: {worst_on:.4} m with the prior, {worst_off:.4} m without");
    assert!(worst_off > 0.005, "without the prior: {worst_off}");
    // A soup can lying on top of a 6 cm box: it rests on the box, not on the table.
    let spec = SceneSpec {
        objects: vec![
            ObjectSpec::Box {
                position: [0.5, 0.1],
                elevation: 0.0,
                mass: None,
                rgb: None,
                size: [0.14, 0.2, 0.06],
                yaw_deg: 0.0,
            },
            ObjectSpec::Cylinder {
                position: [0.5, 0.1],
                elevation: 0.06,
                mass: None,
                rgb: None,
                radius: 0.033,
                height: 0.1,
                lying: true,
                yaw_deg: 90.0,
            },
        ],
        ..SceneSpec::default()
    };
    let on = fitted(&spec, 1, true);
    let off = fitted(&spec, 1, false);
    assert_eq!(on[1], off[1], "the can on the box was refitted");
    let Some(Primitive::Cylinder { cylinder, .. }) = &on[1] else {
        panic!("the can on the box: {:?}", on[1]);
    };
    assert!(
        cylinder.point.z - table.top_z > 0.07,
        "{:?}",
        cylinder.point
    );
}
