//! The JSON that `primgrasp segment --json` prints. Field names are a contract other tools read:
//! extend, never rename.

use primgrasp_cloud::frames::pose_to_xyz_xyzw;
use primgrasp_segment::TableScene;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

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
    /// `detect`: the primitive (sphere, cylinder, box), or null when unclassifiable.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub primitive: Option<Option<&'static str>>,
    /// `detect`: why the object could not be classified.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict: Option<String>,
    /// `detect`: Δ (eq. 5).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delta: Option<f64>,
    /// `detect`: the paper's Table I answer from Δ.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub table_one: Option<&'static str>,
    /// `detect`: the primitive's parameters.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fit: Option<serde_json::Value>,
    /// `detect`: the grasps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasps: Option<Vec<GraspJson>>,
}

/// One grasp, base frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspJson {
    /// top, side or pinch.
    pub kind: Cow<'static, str>,
    /// Semantic label.
    pub label: Cow<'static, str>,
    /// The object's id.
    pub object_id: usize,
    /// Tool-frame origin, m.
    pub position: [f64; 3],
    /// Tool-frame orientation, quaternion x y z w.
    pub orientation_xyzw: [f64; 4],
    /// The tool pose as a row-major 4×4 matrix.
    pub pose: [[f64; 4]; 4],
    /// The paper's g_p, g'_p, g1 and g2.
    pub g_p: [f64; 3],
    /// See `g_p`.
    pub g_p_prime: [f64; 3],
    /// See `g_p`.
    pub g1: [f64; 3],
    /// See `g_p`.
    pub g2: [f64; 3],
    /// The object's width across the closing axis at g'_p, m (what the fingers close on).
    #[serde(default)]
    pub width: f64,
    /// The friction coefficient this grasp needs to hold the primitive against gravity
    /// (`robustness::mu_required`; null: it cannot hold).
    #[serde(default)]
    pub mu_required: Option<f64>,
    /// `feasible`'s verdict.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub feasibility: Option<FeasibilityJson>,
}

/// `feasible`'s verdict on one grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeasibilityJson {
    /// `feasible` or `rejected`.
    pub verdict: Cow<'static, str>,
    /// Rejection code: too_wide, out_of_reach, ik_failed, collision_at_grasp, collision_at_pregrasp.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<Cow<'static, str>>,
    /// Figures or what touched what.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
    /// For collisions: table, object, target or self.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub with: Option<Cow<'static, str>>,
    /// The grasp configuration (rad, `robot.joint_names` order).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    /// The pre-grasp configuration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pregrasp_q: Option<Vec<f64>>,
    /// The tool pose reached, `[x, y, z, qx, qy, qz, qw]` (inside the grasp's TSR).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tool_pose: Option<[f64; 7]>,
    /// The friction the grasp needs at `tool_pose` (`mu_required` of the grasp carried there;
    /// absent when rejected, null when it cannot hold).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tool_mu_required: Option<Option<f64>>,
    /// Time spent on this grasp, ms.
    #[serde(default)]
    pub ms: f64,
}

impl FeasibilityJson {
    /// From a verdict.
    pub fn new(v: &primgrasp_plan::Verdict) -> Self {
        use primgrasp_plan::Verdict;
        match v {
            Verdict::Feasible {
                q,
                pregrasp_q,
                tool,
                mu_required,
                ms,
            } => FeasibilityJson {
                verdict: "feasible".into(),
                reason: None,
                detail: None,
                with: None,
                q: Some(q.clone()),
                pregrasp_q: Some(pregrasp_q.clone()),
                tool_pose: Some(primgrasp_cloud::frames::pose_to_xyz_xyzw(tool)),
                tool_mu_required: Some(mu_required.is_finite().then_some(*mu_required)),
                ms: *ms,
            },
            Verdict::Rejected {
                reason,
                detail,
                with,
                ms,
            } => FeasibilityJson {
                verdict: "rejected".into(),
                reason: Some(reason.code().into()),
                detail: Some(detail.clone()),
                with: with.map(Cow::Borrowed),
                q: None,
                pregrasp_q: None,
                tool_pose: None,
                tool_mu_required: None,
                ms: *ms,
            },
        }
    }
}

/// The robot a report's configurations belong to.
#[derive(Debug, Serialize)]
pub struct RobotJson {
    /// The tool link.
    pub tip_link: String,
    /// Planning joints, URDF order.
    pub joint_names: Vec<String>,
}

fn p3(p: &nalgebra::Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

impl GraspJson {
    /// From a grasp of object `object_id`.
    pub fn new(g: &primgrasp_grasp::Grasp, object_id: usize) -> Self {
        let x = primgrasp_cloud::frames::pose_to_xyz_xyzw(&g.base_from_tool);
        GraspJson {
            kind: g.kind.name().into(),
            label: g.label.into(),
            object_id,
            position: [x[0], x[1], x[2]],
            orientation_xyzw: [x[3], x[4], x[5], x[6]],
            pose: primgrasp_cloud::frames::pose_to_matrix_rows(&g.base_from_tool),
            g_p: p3(&g.g_p),
            g_p_prime: p3(&g.g_p_prime),
            g1: p3(&g.g1),
            g2: p3(&g.g2),
            width: g.width,
            mu_required: g.mu_required.is_finite().then_some(g.mu_required),
            feasibility: None,
        }
    }
}

/// The `fit` object of a shape.
pub fn fit_json(s: &primgrasp_shape::classify::Shape) -> serde_json::Value {
    use primgrasp_shape::classify::Primitive;
    use serde_json::json;
    let score = |k: usize| {
        s.scores[k]
            .map(|sc| json!({"inlier_ratio": sc.inlier_ratio, "rms": sc.rms, "msac": sc.msac}))
    };
    let scores = json!({"sphere": score(0), "cylinder": score(1), "planes": score(2)});
    match &s.primitive {
        Primitive::Sphere(sp) => {
            json!({"center": p3(&sp.center), "radius": sp.radius, "scores": scores})
        }
        Primitive::Cylinder {
            cylinder,
            centroid,
            middle,
            height,
            upright,
            protrusion,
        } => json!({
            "point": p3(&cylinder.point), "axis": v3(&cylinder.axis), "radius": cylinder.radius,
            "centroid": p3(centroid), "middle": p3(middle), "height": height, "upright": upright,
            "protrusion": protrusion.map(|p| json!({"centroid": p3(&p.centroid), "direction_away": v3(&p.away), "points": p.points})),
            "scores": scores}),
        Primitive::Box {
            centroid,
            center,
            v0,
            v1,
            extents,
            planes,
        } => json!({
            "centroid": p3(centroid), "center": p3(center), "v0": v3(v0), "v1": v3(v1), "extents": v3(extents),
            "planes": planes.iter().map(|pl| json!({"normal": v3(&pl.plane.normal), "offset": pl.plane.d, "centroid": p3(&pl.centroid), "inliers": pl.inliers.len()})).collect::<Vec<_>>(),
            "scores": scores}),
    }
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
    /// `feasible`: the robot whose configurations the grasps carry.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<RobotJson>,
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// One object's detection result.
pub type Detection = Result<
    (
        primgrasp_shape::classify::Shape,
        Vec<primgrasp_grasp::Grasp>,
    ),
    primgrasp_shape::classify::Unclassifiable,
>;

impl SegmentJson {
    /// Adds `detect`'s fields, one detection per object in order.
    pub fn with_detections(mut self, detections: &[Detection]) -> Self {
        for (o, d) in self.objects.iter_mut().zip(detections) {
            match d {
                Ok((s, g)) => {
                    o.primitive = Some(Some(s.kind.name()));
                    o.delta = Some(s.delta);
                    o.table_one = Some(s.table_one.name());
                    o.fit = Some(fit_json(s));
                    o.grasps = Some(g.iter().map(|g| GraspJson::new(g, o.id)).collect());
                }
                Err(e) => {
                    o.primitive = Some(None);
                    o.verdict = Some(e.to_string());
                    o.grasps = Some(Vec::new());
                }
            }
        }
        self
    }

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
                        primitive: None,
                        verdict: None,
                        delta: None,
                        table_one: None,
                        fit: None,
                        grasps: None,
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
            robot: None,
        }
    }
}
