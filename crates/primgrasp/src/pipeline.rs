//! The pipeline as plain functions: segmentation, then shape analysis and grasps per object.

use crate::report::Detection;
use anyhow::{Context, Result};
use primgrasp_cloud::frames::Pose;
use primgrasp_cloud::Cloud;
use primgrasp_grasp::Gripper;
use primgrasp_segment::ObjectCloud;
use primgrasp_segment::{segment_with, SegmentParams, SegmentWorkspace, TableScene};
use primgrasp_shape::classify::{analyse_with_normals, Shape, ShapeParams, Unclassifiable};
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// Shape analysis of one segmented object: σ on its smoothed points, the fits on its voxels,
/// with the normals segmentation's MLS already took when they are at the shape's normal radius.
pub fn analyse_object(
    o: &ObjectCloud,
    camera: &nalgebra::Point3<f64>,
    shape: &ShapeParams,
) -> Result<Shape, Unclassifiable> {
    let normals = (o.normal_radius == shape.normal_radius).then_some(&o.normals[..]);
    analyse_with_normals(&o.points, &o.voxels, normals, camera, shape)
}

/// Segments `cloud` and analyses every object. Returns the scene, one detection per object and
/// the time of the detection stage, ms.
pub fn detect(
    cloud: &Cloud,
    base_from_camera: Option<&Pose>,
    seg: &SegmentParams,
    shape: &ShapeParams,
    gripper: &Gripper,
) -> Result<(TableScene, Vec<Detection>, f64), primgrasp_segment::SegmentError> {
    detect_with(
        &mut SegmentWorkspace::default(),
        cloud,
        base_from_camera,
        seg,
        shape,
        gripper,
    )
}

/// [`detect`] for a stream of frames: the segmentation reuses `ws`'s buffers.
pub fn detect_with(
    ws: &mut SegmentWorkspace,
    cloud: &Cloud,
    base_from_camera: Option<&Pose>,
    seg: &SegmentParams,
    shape: &ShapeParams,
    gripper: &Gripper,
) -> Result<(TableScene, Vec<Detection>, f64), primgrasp_segment::SegmentError> {
    let mut scene = segment_with(ws, cloud, base_from_camera, seg)?;
    let t = Instant::now();
    let camera = nalgebra::Point3::from(scene.base_from_camera.translation.vector);
    // Each object on its own, in parallel (rayon); the results keep the objects' order, so they
    // do not depend on the number of threads.
    let analyse = |o: ObjectCloud| -> Vec<(ObjectCloud, Result<Shape, Unclassifiable>)> {
        let s = analyse_object(&o, &camera, shape);
        match (&s, &shape.split_touching) {
            (Ok(whole), Some(sp)) => {
                match split_touching(&o, whole, &camera, &scene.plane, shape, sp) {
                    Some(parts) => parts
                        .into_iter()
                        .map(|p| {
                            let s = analyse_object(&p, &camera, shape);
                            (p, s)
                        })
                        .collect(),
                    None => vec![(o, s)],
                }
            }
            _ => vec![(o, s)],
        }
    };
    // On one thread, or with fewer than three objects, on the calling thread, as segmentation
    // does its clusters.
    let parallel = primgrasp_segment::in_parallel(scene.objects.len());
    let objects = std::mem::take(&mut scene.objects);
    let mut analysed: Vec<(ObjectCloud, Result<Shape, Unclassifiable>)> = if parallel {
        objects.into_par_iter().map(analyse).collect::<Vec<_>>()
    } else {
        objects.into_iter().map(analyse).collect()
    }
    .into_iter()
    .flatten()
    .collect();
    // Most points first, as segmentation orders them.
    analysed.sort_by_key(|(o, _)| std::cmp::Reverse(o.indices.len()));
    let (clouds, mut shapes): (Vec<ObjectCloud>, Vec<_>) = analysed.into_iter().unzip();
    for (k, s) in shapes.iter_mut().enumerate() {
        if let Ok(s) = s {
            let others = || {
                clouds
                    .iter()
                    .enumerate()
                    .filter(move |&(j, _)| j != k)
                    .flat_map(|(_, o)| o.voxels.iter())
            };
            rest_on_table(s, &scene.plane, seg.height_min, others());
            if shape.lie_on_table {
                lie_on_table(
                    s,
                    &clouds[k].voxels,
                    &scene.plane,
                    seg.height_min,
                    shape,
                    others(),
                );
            }
        }
    }
    let with_grasps = |s: Result<Shape, Unclassifiable>| -> Detection {
        s.map(|s| {
            let g = primgrasp_grasp::grasps(&s, gripper);
            (s, g)
        })
    };
    let det: Vec<Detection> = if parallel {
        shapes.into_par_iter().map(with_grasps).collect()
    } else {
        shapes.into_iter().map(with_grasps).collect()
    };
    for (id, mut o) in clouds.into_iter().enumerate() {
        o.id = id;
        scene.objects.push(o);
    }
    Ok((scene, det, t.elapsed().as_secs_f64() * 1e3))
}

/// A box whose lowest points lie within the prism's cut of the support plane stands on it: its
/// bottom reaches the plane. Segmentation keeps only points at least `height_min` above the
/// plane (PCL's prism band), so the points of a box standing on the table stop about that far
/// above it, and the box fitted to them is that much short: a 2 cm chocolate bar came out
/// 1.4 cm tall, and its top grasp's fingertips, kept `TABLE_CLEARANCE` above the box's bottom,
/// closed 4 mm under its top and slid off. A box whose bottom is higher, or that has any of
/// `others` (the other objects' points) under it within its footprint (a box standing on a
/// flat box), keeps its points' extent.
pub fn rest_on_table<'a>(
    s: &mut Shape,
    table: &primgrasp_cloud::geom::Plane,
    height_min: f64,
    others: impl IntoIterator<Item = &'a nalgebra::Point3<f64>>,
) {
    if let primgrasp_shape::classify::Primitive::Box {
        center,
        extents,
        v0,
        v1,
        ..
    } = &mut s.primitive
    {
        let up = nalgebra::Vector3::z();
        let bottom = *center - up * (extents.z / 2.0);
        // The plane's height under the bottom, along base z.
        let along = table.normal.dot(&up);
        if along.abs() < 0.5 {
            return;
        }
        let gap = table.signed_distance(&bottom) / along;
        // The cut plus as much again for range noise and smoothing at the face's lower edge.
        if !(gap > 0.0 && gap <= 2.0 * height_min) {
            return;
        }
        let beneath = others.into_iter().any(|p| {
            let d = p - bottom;
            d.z < 0.0 && d.dot(v0).abs() <= extents.x / 2.0 && d.dot(v1).abs() <= extents.y / 2.0
        });
        if !beneath {
            extents.z += gap;
            *center -= up * (gap / 2.0);
        }
    }
}

/// A cylinder lying on the table touches it: its axis runs parallel to the table, one radius
/// above it. A lying cylinder's free fit sees only the upper half a camera shows, and can come
/// out narrow and high (soak seed 25: a 3.3 cm soup can fitted 2.6 cm, its axis 3.8 cm over the
/// table and tilted 4°; its top-lateral grasp then slipped). A cylinder that lies (its axis
/// within `lying_deg` of the table), whose lowest `points` reach the prism's cut of the table
/// (within `2 × height_min`, as [`rest_on_table`]'s boxes) and that has none of `others` under
/// it within its footprint (a can lying on a box) is refitted touching the table
/// ([`primgrasp_shape::fit::fit_lying_cylinder`], its points within 2ε); its centroid and middle
/// move onto the new axis, and its visible length stays.
pub fn lie_on_table<'a>(
    s: &mut Shape,
    points: &[nalgebra::Point3<f64>],
    table: &primgrasp_cloud::geom::Plane,
    height_min: f64,
    shape: &ShapeParams,
    others: impl IntoIterator<Item = &'a nalgebra::Point3<f64>>,
) {
    let primgrasp_shape::classify::Primitive::Cylinder {
        cylinder,
        centroid,
        middle,
        height,
        upright: false,
        ..
    } = &mut s.primitive
    else {
        return;
    };
    // The table's normal toward the object.
    let flip = if table.signed_distance(&cylinder.point) >= 0.0 {
        1.0
    } else {
        -1.0
    };
    let n = table.normal * flip;
    let above = |p: &nalgebra::Point3<f64>| flip * table.signed_distance(p);
    if cylinder.axis.dot(&n).abs() > shape.lying_deg.to_radians().sin() {
        return;
    }
    let Some(lowest) = points.iter().map(above).min_by(f64::total_cmp) else {
        return;
    };
    if lowest > 2.0 * height_min {
        return;
    }
    let half = *height / 2.0;
    let beneath = others.into_iter().any(|p| {
        let v = p - *middle;
        let along = v.dot(&cylinder.axis);
        let across = (v - cylinder.axis * along - n * v.dot(&n)).norm();
        above(p) < lowest && along.abs() <= half && across <= cylinder.radius
    });
    if beneath {
        return;
    }
    let Some(c) =
        primgrasp_shape::fit::fit_lying_cylinder(points, cylinder, table, 2.0 * shape.fit.distance)
    else {
        return;
    };
    let onto = |p: &nalgebra::Point3<f64>| c.point + c.axis * c.axis.dot(&(p - c.point));
    *centroid = onto(centroid);
    *middle = onto(middle);
    *cylinder = c;
}

/// The two touching objects an object is, when one model explains it badly and a cylinder and
/// another model explain it ([`primgrasp_shape::split`]): its voxels split, and its smoothed and
/// raw points given to the part of their nearest voxel.
fn split_touching(
    o: &ObjectCloud,
    whole: &Shape,
    camera: &nalgebra::Point3<f64>,
    table: &primgrasp_cloud::geom::Plane,
    shape: &ShapeParams,
    sp: &primgrasp_shape::split::TouchSplit,
) -> Option<Vec<ObjectCloud>> {
    use nalgebra::{Point3, Vector3};
    let single = whole
        .scores
        .iter()
        .flatten()
        .map(|s| s.inlier_ratio)
        .fold(0.0, f64::max);
    if single >= sp.max_single || o.normals.len() != o.voxels.len() {
        return None;
    }
    let normals: Vec<Vector3<f64>> = o
        .normals
        .iter()
        .zip(&o.voxels)
        .map(|(n, p)| primgrasp_shape::variation::toward(n, p, camera))
        .collect();
    let parts = primgrasp_shape::split::split_touching(
        &o.voxels,
        &normals,
        single,
        whole.cylinder_fit.as_ref(),
        &shape.fit,
        sp,
    )?;
    let mut part_of = vec![0u8; o.voxels.len()];
    for &k in &parts[1] {
        part_of[k as usize] = 1;
    }
    let tree = primgrasp_cloud::kdtree::KdTree::new(&o.voxels);
    let nearest = |p: &Point3<f64>| tree.nearest_one(p).map_or(0, |(k, _)| part_of[k]);
    let smoothed: Vec<u8> = o.points.iter().map(nearest).collect();
    let raw: Vec<u8> = o.raw_points.iter().map(nearest).collect();
    let out: Vec<ObjectCloud> = (0..2u8)
        .map(|k| {
            let voxel_idx: Vec<usize> = (0..o.voxels.len()).filter(|&v| part_of[v] == k).collect();
            let raw_idx: Vec<usize> = (0..raw.len()).filter(|&i| raw[i] == k).collect();
            let raw_points: Vec<Point3<f64>> = raw_idx.iter().map(|&i| o.raw_points[i]).collect();
            let centroid = Point3::from(
                raw_points.iter().map(|p| p.coords).sum::<Vector3<f64>>()
                    / raw_points.len().max(1) as f64,
            );
            ObjectCloud {
                id: o.id,
                indices: raw_idx.iter().map(|&i| o.indices[i]).collect(),
                bounds: primgrasp_segment::upright_box(&raw_points, table),
                raw_points,
                points: o
                    .points
                    .iter()
                    .zip(&smoothed)
                    .filter(|(_, &s)| s == k)
                    .map(|(p, _)| *p)
                    .collect(),
                voxels: voxel_idx.iter().map(|&v| o.voxels[v]).collect(),
                normals: voxel_idx.iter().map(|&v| o.normals[v]).collect(),
                normal_radius: o.normal_radius,
                centroid,
            }
        })
        .collect();
    out.iter().all(|p| !p.raw_points.is_empty()).then_some(out)
}

/// [`detect`] on a synthetic scan, in its known base frame, with the default parameters.
pub fn detect_scan(
    scan: &primgrasp_synth::Scan,
    gripper: &Gripper,
) -> Result<(TableScene, Vec<Detection>, f64), primgrasp_segment::SegmentError> {
    detect(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &SegmentParams::default(),
        &ShapeParams::default(),
        gripper,
    )
}

/// `detect --json`: the scene, every object's primitive and grasps, and the stage times
/// (`load_ms` for reading the cloud, `detect_ms` for the shape analysis and grasps).
pub fn detect_json(
    scene: &TableScene,
    det: &[Detection],
    indices: bool,
    load_ms: f64,
    detect_ms: f64,
) -> crate::report::SegmentJson {
    let mut j = crate::report::SegmentJson::new(scene, indices, load_ms).with_detections(det);
    j.timings_ms.insert(
        "detection".into(),
        serde_json::json!((detect_ms * 1000.0).round() / 1000.0),
    );
    j.timings_ms.insert(
        "total".into(),
        serde_json::json!(((scene.timings.total + detect_ms) * 1000.0).round() / 1000.0),
    );
    j
}

/// The gripper of a robot folder's `robot.toml` (`[gripper]`); the built-in MICO figures when
/// `dir` is `None` and `robots/mico` is not in the working directory.
pub fn load_gripper(dir: Option<&Path>) -> Result<Gripper> {
    let default = Path::new("robots/mico");
    let dir = match dir {
        Some(d) => d,
        None if default.join("robot.toml").is_file() => default,
        None => return Ok(Gripper::MICO),
    };
    let path = dir.join("robot.toml");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read the robot config", path.display()))?;
    #[derive(serde::Deserialize)]
    struct Config {
        gripper: Gripper,
    }
    let c: Config = toml::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: {}",
            path.display(),
            crate::pickcmd::toml_error(&text, &e)
        )
    })?;
    for (name, v) in [
        ("opening", c.gripper.opening),
        ("finger_length", c.gripper.finger_length),
        ("palm_depth", c.gripper.palm_depth),
        ("pad_depth", c.gripper.pad_depth),
        ("max_depth", c.gripper.max_depth),
    ] {
        if !(v.is_finite() && (0.0..1.0).contains(&v)) {
            anyhow::bail!(
                "{}: gripper.{name} = {v} is not a length in metres in [0, 1)",
                path.display()
            );
        }
    }
    Ok(c.gripper)
}
