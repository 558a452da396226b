//! The JSON that `primgrasp segment --json` prints. Field names are a contract other tools read:
//! extend, never rename.

use primgrasp_cloud::frames::pose_to_xyz_xyzw;
use primgrasp_segment::TableScene;
use serde::Serialize;

/// The support plane, base frame: `normal · p + offset = 0`, normal up.
#[derive(Debug, Serialize)]
pub struct PlaneJson {
    /// Unit normal.
    pub normal: [f64; 3],
    /// Offset d, m.
    pub offset: f64,
    /// Number of RANSAC inliers.
    pub inliers: usize,
}

/// An upright bounding box.
#[derive(Debug, Serialize)]
pub struct BoundsJson {
    /// Box centre, m.
    pub center: [f64; 3],
    /// Yaw of the box x axis about base z, rad.
    pub yaw: f64,
    /// Full size along the box axes, m.
    pub size: [f64; 3],
}

/// One object.
#[derive(Debug, Serialize)]
pub struct ObjectJson {
    /// Id, largest first.
    pub id: usize,
    /// Points in the cluster after outlier removal.
    pub num_points: usize,
    /// Centroid, base frame, m.
    pub centroid: [f64; 3],
    /// Row-major indices into the input cloud (with `--indices`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub indices: Option<Vec<u32>>,
    /// Upright bounds.
    pub bounds: BoundsJson,
}

/// The frame the output is in.
#[derive(Debug, Serialize)]
pub struct FrameJson {
    /// The output frame's name.
    pub frame_id: &'static str,
    /// The camera pose in it, `[x, y, z, qx, qy, qz, qw]`.
    pub base_from_camera: [f64; 7],
    /// True when no `--camera-pose` was given and the frame was estimated from the plane.
    pub estimated: bool,
}

/// `segment --json`.
#[derive(Debug, Serialize)]
pub struct SegmentJson {
    /// The support plane, base frame.
    pub support_plane: PlaneJson,
    /// The support plane in the cloud's own (camera) frame, normal toward the camera.
    pub support_plane_camera: PlaneJson,
    /// The objects.
    pub objects: Vec<ObjectJson>,
    /// The output frame.
    pub frame: FrameJson,
    /// Stage times, ms.
    pub timings_ms: serde_json::Map<String, serde_json::Value>,
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl SegmentJson {
    /// Builds the report; `load_ms` is the file-load time.
    pub fn new(scene: &TableScene, with_indices: bool, load_ms: f64) -> Self {
        let t = &scene.timings;
        let mut timings = serde_json::Map::new();
        for (k, v) in [
            ("load", load_ms),
            ("prepare", t.prepare),
            ("plane", t.plane),
            ("prism", t.prism),
            ("clustering", t.clustering),
            ("filtering", t.filtering),
            ("total", t.total),
        ] {
            timings.insert(k.into(), serde_json::json!((v * 1000.0).round() / 1000.0));
        }
        let n = scene.plane_inliers.len();
        SegmentJson {
            support_plane: PlaneJson {
                normal: v3(&scene.plane.normal),
                offset: scene.plane.d,
                inliers: n,
            },
            support_plane_camera: PlaneJson {
                normal: v3(&scene.plane_camera.normal),
                offset: scene.plane_camera.d,
                inliers: n,
            },
            objects: scene
                .objects
                .iter()
                .map(|o| {
                    let b = &o.bounds;
                    ObjectJson {
                        id: o.id,
                        num_points: o.indices.len(),
                        centroid: [o.centroid.x, o.centroid.y, o.centroid.z],
                        indices: with_indices.then(|| o.indices.clone()),
                        bounds: BoundsJson {
                            center: v3(&b.base_from_box.translation.vector),
                            yaw: b.base_from_box.rotation.euler_angles().2,
                            size: v3(&(b.half_extents * 2.0)),
                        },
                    }
                })
                .collect(),
            frame: FrameJson {
                frame_id: if scene.frame_estimated {
                    "table"
                } else {
                    "base"
                },
                base_from_camera: pose_to_xyz_xyzw(&scene.base_from_camera),
                estimated: scene.frame_estimated,
            },
            timings_ms: timings,
        }
    }
}
