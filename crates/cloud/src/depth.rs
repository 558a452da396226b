//! Depth images: a 16-bit PNG plus pinhole intrinsics becomes an organized cloud in the optical
//! camera frame (x right, y down, z forward). A depth of 0 means "no measurement" and becomes NaN.

use crate::{Cloud, CloudError};
use std::path::Path;

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

impl Intrinsics {
    /// The Kinect v1 defaults that PCL and the mOSD scenes use: fx = fy = 525, cx = 319.5, cy = 239.5.
    pub const KINECT: Self = Self {
        fx: 525.0,
        fy: 525.0,
        cx: 319.5,
        cy: 239.5,
    };
}

/// Converts a row-major depth image (raw units × `scale` = metres) to an organized cloud.
pub fn depth_to_cloud(
    depth: &[u16],
    width: usize,
    height: usize,
    k: &Intrinsics,
    scale: f64,
) -> Cloud {
    let mut points = Vec::with_capacity(width * height);
    for r in 0..height {
        for c in 0..width {
            let d = depth[r * width + c];
            if d == 0 {
                points.push([f32::NAN; 3]);
            } else {
                let z = d as f64 * scale;
                points.push([
                    ((c as f64 - k.cx) * z / k.fx) as f32,
                    ((r as f64 - k.cy) * z / k.fy) as f32,
                    z as f32,
                ]);
            }
        }
    }
    Cloud {
        width,
        height,
        points,
        ..Cloud::default()
    }
}

/// Reads a 16-bit depth PNG. `scale` converts raw values to metres (0.001 for millimetres).
pub fn read_depth_png(path: &Path, k: &Intrinsics, scale: f64) -> Result<Cloud, CloudError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(CloudError::InvalidValue {
            what: "depth scale".into(),
            message: format!("{scale} is not a positive number of metres per unit"),
        });
    }
    for (n, v) in [("fx", k.fx), ("fy", k.fy), ("cx", k.cx), ("cy", k.cy)] {
        if !v.is_finite() || (n.starts_with('f') && v <= 0.0) {
            return Err(CloudError::InvalidValue {
                what: format!("intrinsic {n}"),
                message: format!("{v} is not valid"),
            });
        }
    }
    let img = image::open(path).map_err(|e| CloudError::Image {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let is16 = matches!(img.color(), image::ColorType::L16);
    if !is16 {
        return Err(CloudError::Image {
            path: path.to_path_buf(),
            message: format!(
                "expected a 16-bit single-channel depth PNG, found {:?}",
                img.color()
            ),
        });
    }
    let g = img.into_luma16();
    let (w, h) = (g.width() as usize, g.height() as usize);
    Ok(depth_to_cloud(g.as_raw(), w, h, k, scale))
}
