//! Loading a cloud from the command line's arguments: a PCD/PLY file, a PointCloud2 message of
//! a ROS recording (MCAP or a ROS 1 bag), or a depth PNG with intrinsics.

use anyhow::{bail, Context, Result};
use primgrasp_cloud::depth::Intrinsics;
use primgrasp_cloud::frames::{parse_pose, Pose};
pub use primgrasp_cloud::recording::Pick;
use primgrasp_cloud::Cloud;
use std::path::Path;

/// Reads `path` (.pcd, .ply, a recording with `pick` choosing the message, or .png with
/// `intrinsics`); a cloud without points is an error naming the file.
pub fn load_cloud(
    path: &Path,
    intrinsics: Option<&str>,
    depth_scale: f64,
    pick: Pick<'_>,
) -> Result<Cloud> {
    let cloud = read_any(path, intrinsics, depth_scale, pick)?;
    if cloud.is_empty() {
        bail!("{}: the cloud has no points", path.display());
    }
    Ok(cloud)
}

fn read_any(
    path: &Path,
    intrinsics: Option<&str>,
    depth_scale: f64,
    pick: Pick<'_>,
) -> Result<Cloud> {
    if primgrasp_cloud::recording::is_recording(path) {
        return Ok(primgrasp_cloud::recording::read_recording(path, pick)?.cloud);
    }
    if pick != Pick::default() {
        bail!(
            "{}: --topic and --message choose a message of a recording (.mcap, .bag, .db3 or a ROS 2 bag folder); this is not one",
            path.display()
        );
    }
    let is_png = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if is_png {
        let Some(k) = intrinsics else {
            bail!(
                "{}: a depth PNG needs --intrinsics fx,fy,cx,cy (pixels)",
                path.display()
            );
        };
        let v = parse_numbers("--intrinsics", k, 4)?;
        let k = Intrinsics {
            fx: v[0],
            fy: v[1],
            cx: v[2],
            cy: v[3],
        };
        return Ok(primgrasp_cloud::depth::read_depth_png(
            path,
            &k,
            depth_scale,
        )?);
    }
    Ok(primgrasp_cloud::io::read_cloud(path)?)
}

/// The cloud at `path` and its camera pose: `pose_arg` as [`camera_pose`] parses it, or `tf` /
/// `tf:FRAME`, read from the recording's `/tf_static` and `/tf`: FRAME ← the cloud's
/// `header.frame_id` at its stamp, FRAME the robot's base link (robot.toml `[robot] base_link`
/// of `robot_dir`, else robots/mico's: `root`) unless given. The recording is read once.
pub fn load_cloud_and_pose(
    path: &Path,
    intrinsics: Option<&str>,
    depth_scale: f64,
    pick: Pick<'_>,
    pose_arg: Option<&str>,
    robot_dir: Option<&Path>,
) -> Result<(Cloud, Option<Pose>)> {
    let Some(frame) = pose_arg.and_then(|a| a.strip_prefix("tf")) else {
        let cloud = load_cloud(path, intrinsics, depth_scale, pick)?;
        return Ok((cloud, camera_pose(pose_arg)?));
    };
    let frame = match frame.strip_prefix(':') {
        Some(f) if !f.is_empty() => f.to_string(),
        None if frame.is_empty() => crate::robotcmd::load_robot(robot_dir)?
            .config
            .robot
            .base_link
            .clone(),
        _ => bail!("--camera-pose tf{frame}: expected tf or tf:FRAME (the frame to give the camera's pose in)"),
    };
    if !primgrasp_cloud::recording::is_recording(path) {
        bail!(
            "{}: --camera-pose tf reads a recording's /tf and /tf_static; this is not a recording (.mcap, .bag, .db3 or a ROS 2 bag folder)",
            path.display()
        );
    }
    let (rec, tree) = primgrasp_cloud::recording::read_recording_tf(path, pick)?;
    if rec.cloud.is_empty() {
        bail!("{}: the cloud has no points", path.display());
    }
    let camera = rec.header.frame_id.as_str();
    let (pose, dt_ns) = tree
        .lookup(&frame, camera, rec.header.stamp_ns())
        .map_err(|e| anyhow::anyhow!("{}: --camera-pose tf: {e}", path.display()))?;
    if dt_ns > 50_000_000 {
        eprintln!(
            "warning: {}: the /tf sample nearest the cloud's stamp on the chain {frame} ← {camera} is {:.0} ms from it",
            path.display(),
            dt_ns as f64 / 1e6
        );
    }
    Ok((rec.cloud, Some(pose)))
}

/// Parses an optional `--camera-pose`, printing a normalisation warning to stderr.
pub fn camera_pose(arg: Option<&str>) -> Result<Option<Pose>> {
    let Some(s) = arg else { return Ok(None) };
    let (p, warn) = parse_pose("--camera-pose", s)?;
    if let Some(w) = warn {
        eprintln!("warning: {w}");
    }
    Ok(Some(p))
}

/// Parses `n` comma-separated finite numbers.
pub fn parse_numbers(what: &str, s: &str, n: usize) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .with_context(|| format!("{what} {s:?}: expected {n} comma-separated numbers"))?;
    if v.len() != n {
        bail!(
            "{what} {s:?}: expected {n} comma-separated numbers, got {}",
            v.len()
        );
    }
    Ok(v)
}
