//! File access at the edges: read any supported cloud by extension, and write files atomically.

use crate::{depth, pcd, ply, Cloud, CloudError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Reads a `.pcd` or `.ply` cloud, or the first PointCloud2 message of a recording's (`.mcap`, ROS 1
/// `.bag`, ROS 2 `.db3` or bag folder) only PointCloud2 topic ([`crate::recording::read_recording`] picks another), chosen by the
/// file's extension.
pub fn read_cloud(path: &Path) -> Result<Cloud, CloudError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("pcd") => pcd::read_pcd(path),
        Some("ply") => ply::read_ply(path),
        _ if crate::recording::is_recording(path) => {
            crate::recording::read_recording(path, crate::recording::Pick::default())
                .map(|r| r.cloud)
        }
        Some("png") => Err(CloudError::InvalidValue {
            what: format!("cloud file {}", path.display()),
            message: "a depth PNG needs the camera's pinhole intrinsics (fx, fy, cx, cy in pixels) to become a cloud (depth::read_depth_png)".into(),
        }),
        _ => Err(CloudError::UnknownFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Reads a whole file, naming it in the error.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, CloudError> {
    std::fs::read(path).map_err(|source| CloudError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `bytes` to `path` atomically: to a temporary file beside it, then a rename, so a reader
/// never sees a partial file and a failure leaves no output behind.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CloudError> {
    let io_err = |source| CloudError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(CloudError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!("the folder {} does not exist", dir.display()),
                ),
            });
        }
    }
    let tmp = temp_path(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io_err)
}

fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Re-exported so callers find every reader here.
pub use depth::read_depth_png;
