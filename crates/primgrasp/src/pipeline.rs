//! The pipeline as plain functions: segmentation, then shape analysis and grasps per object.

use crate::report::Detection;
use anyhow::{Context, Result};
use primgrasp_cloud::frames::Pose;
use primgrasp_cloud::Cloud;
use primgrasp_grasp::Gripper;
use primgrasp_segment::ObjectCloud;
use primgrasp_segment::{segment_with, SegmentParams, SegmentWorkspace, TableScene};
use primgrasp_shape::classify::{analyse_with_normals, Shape, ShapeParams, Unclassifiable};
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
    let scene = segment_with(ws, cloud, base_from_camera, seg)?;
    let t = Instant::now();
    let camera = nalgebra::Point3::from(scene.base_from_camera.translation.vector);
    let det: Vec<Detection> = scene
        .objects
        .iter()
        .map(|o| {
            let s = analyse_object(o, &camera, shape)?;
            let g = primgrasp_grasp::grasps(&s, gripper);
            Ok((s, g))
        })
        .collect();
    Ok((scene, det, t.elapsed().as_secs_f64() * 1e3))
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
    let c: Config =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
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
