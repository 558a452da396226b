//! Loading a cloud from the command line's arguments: a PCD/PLY file, a PointCloud2 message of
//! an MCAP recording, or a depth PNG with intrinsics.

use anyhow::{bail, Context, Result};
use primgrasp_cloud::depth::Intrinsics;
use primgrasp_cloud::frames::{parse_pose, Pose};
pub use primgrasp_cloud::recording::Pick;
use primgrasp_cloud::Cloud;
use std::path::Path;

/// Reads `path` (.pcd, .ply, .mcap with `pick` choosing the message, or .png with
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
    let ext = |x: &str| {
        path.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case(x))
    };
    if ext("mcap") {
        return Ok(primgrasp_cloud::recording::read_recording(path, pick)?.cloud);
    }
    if pick != Pick::default() {
        bail!(
            "{}: --topic and --message choose a message of an .mcap recording; this is not one",
            path.display()
        );
    }
    let is_png = ext("png");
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
