//! `primgrasp pick` and `primgrasp validate`, and the pick scene files they read.
//!
//! A pick scene (TOML, `deny_unknown_fields`; paths relative to the file):
//!
//! ```toml
//! [robot]
//! config = "../../robots/mico"   # folder with robot.toml (default: robots/mico, else built in)
//! start = "Home"                 # a [named] configuration, or [q1, …, q6] in rad
//! # urdf = "my_mico.urdf"        # optional: a URDF instead of the one robot.toml names
//! # base_pose = [0, 0, 0, 0, 0, 0, 1]   # optional: world_from_base (x y z qx qy qz qw)
//!
//! [cloud]                        # one of: synth, path, depth
//! synth = "../tabletop_three.toml"   # a synth scene spec, rendered with `seed`
//! seed = 0                       # the noise seed; above 2^63 − 1 as a string: "18446744073709551615"
//! # path = "scan.pcd"            # a PCD or PLY file
//! # depth = "depth.png"          # a 16-bit depth PNG, with intrinsics = [fx, fy, cx, cy], depth_scale
//! # camera_pose = [x, y, z, qx, qy, qz, qw]   # world_from_camera (synth scenes carry their own)
//! # camera_pose = "tf"           # a recording's: from its /tf_static and /tf, in the base link
//! #                              # ("tf:FRAME": in FRAME, the world frame of base_pose)
//!
//! [target]                       # optional: pick only the object nearest this table point
//! near = [0.45, 0.0]
//!
//! [planner]                      # optional
//! time_limit = 1.0               # RRT-Connect, s per grasp
//! seed = 0                       # OMPL's process seed and the IK seeds
//! range = 0.0                    # RRT-Connect range, rad (0: OMPL's default)
//! lift = 0.10                    # m
//!
//! [gripper]                      # optional overrides of robot.toml's [gripper]
//! opening = 0.12
//!
//! [expect]                       # the scene's known answer (the integration tests check it)
//! outcome = "picked"             # or "no_pick"
//! label = "top"                  # optional: the grasp label picked
//! primitive = "cylinder"         # optional: the picked object's primitive
//! reasons = ["out_of_reach"]     # no_pick: every grasp's reason is one of these
//! ```

use crate::input::load_cloud;
use crate::report::GraspJson;
use crate::robotcmd::load_robot;
use anyhow::{bail, Context, Result};
use nalgebra::Point3;
use primgrasp_cloud::frames::pose_from_xyz_xyzw;
use primgrasp_cloud::frames::Pose;
use primgrasp_cloud::Cloud;
use primgrasp_grasp::{Grasp, Gripper};
use primgrasp_plan::{pick, scene_world, Attempt, Checker, FeasibilityParams, PickParams, Plan};
use primgrasp_robot::Robot;
use primgrasp_shape::classify::Shape;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `[robot]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Robot folder.
    pub config: Option<PathBuf>,
    /// A URDF to use instead of the one robot.toml names.
    pub urdf: Option<PathBuf>,
    /// The robot base in the scene's world frame (world_from_base, x y z qx qy qz qw); the
    /// camera pose and the synthetic scene are in the world frame. Default: identity.
    pub base_pose: Option<[f64; 7]>,
    /// Start: a name or joint values.
    pub start: Option<Start>,
}

/// A start configuration.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum Start {
    /// A `[named]` configuration.
    Named(String),
    /// Joint values, rad.
    Values(Vec<f64>),
}

/// `[cloud]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CloudSpec {
    /// A synth scene spec.
    pub synth: Option<PathBuf>,
    /// Its noise seed: a whole number, or one written as a string where it is above TOML's
    /// integers (2^63 − 1), as `eval grasps --save-misses` writes its views' seeds.
    #[serde(default, deserialize_with = "seed_u64")]
    pub seed: u64,
    /// A PCD / PLY file, or an MCAP recording (with `topic` and `message`).
    pub path: Option<PathBuf>,
    /// The PointCloud2 topic of an MCAP `path` (needed when it has more than one).
    pub topic: Option<String>,
    /// Which message of that topic, from 0.
    #[serde(default)]
    pub message: usize,
    /// A depth PNG.
    pub depth: Option<PathBuf>,
    /// Pinhole intrinsics of the depth PNG.
    pub intrinsics: Option<[f64; 4]>,
    /// Metres per depth unit.
    pub depth_scale: Option<f64>,
    /// world_from_camera, x y z qx qy qz qw; or `"tf"` / `"tf:FRAME"` for a recording's own
    /// `/tf_static` and `/tf`.
    pub camera_pose: Option<ScenePose>,
}

/// A seed from TOML: any u64, as an integer (TOML's stop at 2^63 − 1) or a string of digits.
fn seed_u64<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<u64, D::Error> {
    struct Seed;
    impl serde::de::Visitor<'_> for Seed {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(
                "a whole number from 0 to 18446744073709551615 (above 2^63 − 1 as a string)",
            )
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<u64, E> {
            u64::try_from(v).map_err(|_| {
                E::custom(format!(
                    "cloud.seed: {v} is negative (a seed is a whole number from 0 to 18446744073709551615)"
                ))
            })
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<u64, E> {
            v.parse().map_err(|_| {
                E::custom(format!(
                    "cloud.seed: {v:?} is not a whole number from 0 to 18446744073709551615"
                ))
            })
        }
    }
    d.deserialize_any(Seed)
}

/// `[cloud] camera_pose`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(
    untagged,
    expecting = "cloud.camera_pose: expected [x, y, z, qx, qy, qz, qw] (world_from_camera), or \"tf\" or \"tf:FRAME\" (from the recording's /tf)"
)]
pub enum ScenePose {
    /// world_from_camera, x y z qx qy qz qw.
    Values([f64; 7]),
    /// `tf`: the camera's pose in the robot's base link, from the recording's transforms;
    /// `tf:FRAME`: in FRAME, which stands for the world frame of `[robot] base_pose`.
    Tf(String),
}

/// `[target]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// A table point (x, y) in the base frame.
    pub near: Option<[f64; 2]>,
}

/// `[planner]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSpec {
    /// s.
    pub time_limit: Option<f64>,
    /// Seed.
    pub seed: Option<u64>,
    /// rad.
    pub range: Option<f64>,
    /// m.
    pub lift: Option<f64>,
}

/// `[gripper]` overrides.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperSpec {
    /// Ω, m.
    pub opening: Option<f64>,
    /// m.
    pub finger_length: Option<f64>,
    /// m.
    pub palm_depth: Option<f64>,
    /// m.
    pub pad_depth: Option<f64>,
    /// m.
    pub max_depth: Option<f64>,
}

/// `[expect]`.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// `picked` or `no_pick`.
    pub outcome: String,
    /// Grasp label picked.
    pub label: Option<String>,
    /// Picked object's primitive.
    pub primitive: Option<String>,
    /// Allowed rejection codes when nothing is picked.
    #[serde(default)]
    pub reasons: Vec<String>,
}

/// A pick scene file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PickScene {
    /// `[robot]`.
    #[serde(default)]
    pub robot: RobotSpec,
    /// `[cloud]`.
    #[serde(default)]
    pub cloud: CloudSpec,
    /// `[target]`.
    #[serde(default)]
    pub target: TargetSpec,
    /// `[planner]`.
    #[serde(default)]
    pub planner: PlannerSpec,
    /// `[gripper]`.
    #[serde(default)]
    pub gripper: GripperSpec,
    /// `[expect]`.
    pub expect: Option<Expect>,
    /// The file's folder.
    #[serde(skip)]
    pub dir: PathBuf,
    /// The file.
    #[serde(skip)]
    pub path: PathBuf,
}

impl PickScene {
    /// Reads a scene file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the pick scene", path.display()))?;
        Self::parse(&text, path)
    }

    /// Parses the text of a scene file at `path` (paths in it are relative to its folder).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let mut s: PickScene = toml::from_str(text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), toml_error(text, &e)))?;
        s.dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        s.path = path.to_path_buf();
        let n = [
            s.cloud.synth.is_some(),
            s.cloud.path.is_some(),
            s.cloud.depth.is_some(),
        ]
        .iter()
        .filter(|x| **x)
        .count();
        if n != 1 {
            bail!(
                "{}: [cloud] needs exactly one of synth, path or depth (has {n})",
                path.display()
            );
        }
        if let Some(e) = &s.expect {
            if e.outcome != "picked" && e.outcome != "no_pick" {
                bail!(
                    "{}: expect.outcome = {:?}: use \"picked\" or \"no_pick\"",
                    path.display(),
                    e.outcome
                );
            }
        }
        Ok(s)
    }

    fn rel(&self, p: &Path) -> PathBuf {
        if p.is_relative() {
            self.dir.join(p)
        } else {
            p.to_path_buf()
        }
    }

    /// The cloud and the camera pose.
    pub fn cloud(&self) -> Result<(Cloud, Pose)> {
        let c = &self.cloud;
        let given = match &c.camera_pose {
            Some(ScenePose::Tf(_)) | None => None,
            Some(ScenePose::Values(v)) => {
                let (p, warn) = pose_from_xyz_xyzw(
                    &format!("{}: cloud.camera_pose", self.path.display()),
                    [v[0], v[1], v[2]],
                    [v[3], v[4], v[5], v[6]],
                )?;
                if let Some(w) = warn {
                    eprintln!("warning: {w}");
                }
                Some(p)
            }
        };
        let base_from_world = match self.robot.base_pose {
            Some(v) => {
                let (p, warn) = pose_from_xyz_xyzw(
                    &format!("{}: robot.base_pose", self.path.display()),
                    [v[0], v[1], v[2]],
                    [v[3], v[4], v[5], v[6]],
                )?;
                if let Some(w) = warn {
                    eprintln!("warning: {w}");
                }
                p.inverse()
            }
            None => Pose::identity(),
        };
        if let (Some(_), Some(ScenePose::Tf(t))) = (&c.synth, &c.camera_pose) {
            bail!(
                "{}: cloud.camera_pose = \"{t}\" reads a recording's /tf; a synth scene carries its own camera pose",
                self.path.display()
            );
        }
        if let Some(s) = &c.synth {
            let spec = primgrasp_synth::SceneSpec::read(&self.rel(s))?;
            let scan = primgrasp_synth::render(&spec, c.seed)?;
            let world_from_camera = given.unwrap_or(scan.base_from_camera);
            return Ok((scan.cloud, base_from_world * world_from_camera));
        }
        let (file, intr) = match (&c.path, &c.depth) {
            (Some(p), _) => (self.rel(p), None),
            (_, Some(d)) => {
                let i = c.intrinsics.with_context(|| {
                    format!(
                        "{}: cloud.depth needs cloud.intrinsics = [fx, fy, cx, cy]",
                        self.path.display()
                    )
                })?;
                (
                    self.rel(d),
                    Some(format!("{},{},{},{}", i[0], i[1], i[2], i[3])),
                )
            }
            _ => bail!("{}: [cloud] has no source", self.path.display()),
        };
        let pick = crate::input::Pick {
            topic: c.topic.as_deref(),
            index: c.message,
        };
        if let Some(ScenePose::Tf(t)) = &c.camera_pose {
            if !t.starts_with("tf") {
                bail!(
                    "{}: cloud.camera_pose = \"{t}\": expected \"tf\", \"tf:FRAME\" or [x, y, z, qx, qy, qz, qw]",
                    self.path.display()
                );
            }
            let dir = self.robot.config.as_ref().map(|p| self.rel(p));
            let (cloud, pose) = crate::input::load_cloud_and_pose(
                &file,
                intr.as_deref(),
                c.depth_scale.unwrap_or(0.001),
                pick,
                Some(t),
                dir.as_deref(),
            )
            .with_context(|| format!("{}: cloud.camera_pose", self.path.display()))?;
            let pose = pose.context("a tf lookup gives a pose")?;
            // "tf" is already in the base link; "tf:FRAME" is FRAME_from_camera, FRAME the
            // world of base_pose.
            let pose = if t == "tf" {
                pose
            } else {
                base_from_world * pose
            };
            return Ok((cloud, pose));
        }
        let cloud = load_cloud(&file, intr.as_deref(), c.depth_scale.unwrap_or(0.001), pick)?;
        let pose = given.with_context(|| format!("{}: cloud.camera_pose is needed for a recorded cloud (world_from_camera, x y z qx qy qz qw)", self.path.display()))?;
        Ok((cloud, base_from_world * pose))
    }

    /// The robot.
    pub fn robot(&self) -> Result<Robot> {
        let dir = self.robot.config.as_ref().map(|p| self.rel(p));
        let Some(urdf) = &self.robot.urdf else {
            return load_robot(dir.as_deref());
        };
        let dir = dir.unwrap_or_else(|| PathBuf::from("robots/mico"));
        let mut config = primgrasp_robot::RobotConfig::read(&dir)?;
        let path = self.rel(urdf);
        let parsed = primgrasp_robot::model::read_urdf(&path)?;
        config.robot.urdf = path.clone();
        Ok(Robot::from_parts(config, parsed, &path)?)
    }

    /// The gripper: the robot folder's, with this file's overrides.
    pub fn gripper(&self) -> Result<Gripper> {
        let dir = self.robot.config.as_ref().map(|p| self.rel(p));
        let mut g = crate::pipeline::load_gripper(dir.as_deref())?;
        let o = &self.gripper;
        for (field, v, slot) in [
            ("opening", o.opening, &mut g.opening),
            ("finger_length", o.finger_length, &mut g.finger_length),
            ("palm_depth", o.palm_depth, &mut g.palm_depth),
            ("pad_depth", o.pad_depth, &mut g.pad_depth),
            ("max_depth", o.max_depth, &mut g.max_depth),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    bail!(
                        "{}: gripper.{field} = {v} is not a length in metres in [0, 1)",
                        self.path.display()
                    );
                }
                *slot = v;
            }
        }
        Ok(g)
    }
}

/// Where a pick's inputs come from.
pub struct PickInput {
    /// The cloud.
    pub cloud: Cloud,
    /// base_from_camera.
    pub camera: Pose,
    /// The robot.
    pub robot: Robot,
    /// The gripper.
    pub gripper: Gripper,
    /// The start configuration.
    pub start: Vec<f64>,
    /// Restrict to the object nearest this table point.
    pub target: Option<[f64; 2]>,
    /// Planner settings.
    pub params: PickParams,
    /// The seed.
    pub seed: u64,
    /// For messages.
    pub name: String,
    /// Where the grasps come from.
    pub grasp_source: GraspSource,
    /// The distance every link keeps from the table and the objects (but the fingers from the
    /// target), m: [`primgrasp_plan::DEFAULT_CLEARANCE_M`], what `validate` checks by default.
    pub clearance: f64,
}

/// Where a pick's grasps come from.
#[derive(Debug, Clone, Default)]
pub enum GraspSource {
    /// Detected: the perceived primitives' grasps (what `pick` does).
    #[default]
    Detected,
    /// The ground-truth primitive of the scene object nearest each detected one (for `eval
    /// grasps`, to tell perception errors from grasp, TSR and planning errors). The collision
    /// world stays the perceived one.
    GroundTruth(Vec<primgrasp_synth::ObjectTruth>),
}

/// `plan.json`, shaped like trajectory_msgs/JointTrajectory: the one type `pick` writes and
/// `validate`, `simulate` and the Python package read back ([`parse_plan`]). Fields added since
/// the first plan files (`executed_grasp`, `velocity_limits`) read as empty when absent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanJson {
    /// Planning joints.
    pub joint_names: Vec<String>,
    /// Samples.
    pub points: Vec<PointJson>,
    /// The grasp picked, as `detect` prints it.
    pub grasp: GraspJson,
    /// Sample at the pre-grasp.
    pub pregrasp_index: usize,
    /// Sample at the grasp.
    pub grasp_index: usize,
    /// Last sample, lifted.
    pub lift_index: usize,
    /// Gripper commands.
    pub gripper: Vec<GripperJson>,
    /// The tool pose the trajectory reaches at `grasp_index` (FK of that point): the grasp as
    /// executed, somewhere in the grasp's TSR (`grasp` is the nominal one).
    #[serde(default)]
    pub executed_grasp: PoseJson,
    /// The joint velocity limits the trajectory is timed to, rad/s, in `joint_names` order (the
    /// URDF's × `--velocity-scale`).
    #[serde(default)]
    pub velocity_limits: Vec<f64>,
    /// Figures.
    #[serde(default)]
    pub stats: serde_json::Value,
}

/// A pose in the base frame: position (m), quaternion x y z w, and the 4×4 matrix.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    /// m.
    pub position: [f64; 3],
    /// Unit quaternion, x y z w.
    pub orientation_xyzw: [f64; 4],
    /// Row-major 4×4 homogeneous matrix.
    pub pose: [[f64; 4]; 4],
}

impl PoseJson {
    /// From an isometry.
    pub fn new(p: &nalgebra::Isometry3<f64>) -> Self {
        let t = p.translation.vector;
        let q = p.rotation;
        let m = p.to_homogeneous();
        let mut pose = [[0.0; 4]; 4];
        for (r, row) in pose.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = r6(m[(r, c)]);
            }
        }
        PoseJson {
            position: [r6(t.x), r6(t.y), r6(t.z)],
            orientation_xyzw: [r6(q.i), r6(q.j), r6(q.k), r6(q.w)],
            pose,
        }
    }
}

/// One trajectory point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointJson {
    /// rad.
    pub positions: Vec<f64>,
    /// rad/s.
    pub velocities: Vec<f64>,
    /// rad/s².
    pub accelerations: Vec<f64>,
    /// s.
    pub time_from_start: f64,
}

/// A gripper command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GripperJson {
    /// s.
    pub time_from_start: f64,
    /// `open` or `close`.
    pub command: std::borrow::Cow<'static, str>,
    /// `close` only: how long the arm holds still for the close, s (the finger travel to the
    /// object's width at the finger speed, plus the settle time of robot.toml's `[gripper]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub close_duration_s: Option<f64>,
    /// `close` only: when the grip is expected to be established and the lift starts, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grip_established_s: Option<f64>,
}

/// Rounded to 1e-9 (velocities, accelerations and times: no 0.30000000000000004 in the file).
fn r6(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

/// The JSON of a plan (deterministic: no timings in it unless `with_times`).
pub fn plan_json(robot: &Robot, plan: &Plan, with_times: bool) -> PlanJson {
    let (v, a) = primgrasp_plan::traj::derivatives(&plan.points, plan.dt);
    let points = plan
        .points
        .iter()
        .enumerate()
        .map(|(i, q)| PointJson {
            // Positions in full (round-trip) precision: the first point is the start exactly.
            positions: q.clone(),
            velocities: v[i].iter().map(|x| r6(*x)).collect(),
            accelerations: a[i].iter().map(|x| r6(*x)).collect(),
            time_from_start: r6(i as f64 * plan.dt),
        })
        .collect();
    let mut stats = serde_json::json!({
        "duration_s": r6(plan.lift_index as f64 * plan.dt),
        "sample_period_s": plan.dt,
        "rrt_waypoints": plan.rrt_waypoints,
        "rrt_validity_checks": plan.rrt_checks,
        "smoothed": plan.smoothed,
        "trust_region_rad": plan.trust_region,
        "object_id": plan.object_id,
        "grasp_index_in_object": plan.grasp_index_in_object,
        "clearance_m": plan.clearance_m,
        "executed_mu_required": plan.executed_mu_required,
    });
    if with_times {
        stats["timings_ms"] = serde_json::to_value(plan.times).unwrap_or_default();
    }
    let executed = robot
        .arm
        .fk(&plan.points[plan.grasp_index.min(plan.points.len().saturating_sub(1))]);
    PlanJson {
        joint_names: robot.joint_names.clone(),
        executed_grasp: PoseJson::new(&executed),
        velocity_limits: plan.velocity_limits.clone(),
        points,
        grasp: GraspJson::new(&plan.grasp, plan.object_id),
        pregrasp_index: plan.pregrasp_index,
        grasp_index: plan.grasp_index,
        lift_index: plan.lift_index,
        gripper: vec![
            GripperJson {
                time_from_start: 0.0,
                command: "open".into(),
                close_duration_s: None,
                grip_established_s: None,
            },
            GripperJson {
                time_from_start: r6(plan.grasp_index as f64 * plan.dt),
                command: "close".into(),
                close_duration_s: Some(r6(plan.close_duration_s)),
                grip_established_s: Some(r6(
                    plan.grasp_index as f64 * plan.dt + plan.close_duration_s
                )),
            },
        ],
        stats,
    }
}

/// The collision world of a detected scene: its table slab (the default thickness) and object
/// hulls, as `pick` plans against it.
pub fn collision_world(
    input: &PickInput,
    scene: &primgrasp_segment::TableScene,
) -> Result<primgrasp_world::World> {
    let thickness = FeasibilityParams::default().table_thickness;
    scene_world(&input.cloud, scene, thickness)
        .map_err(|e| anyhow::anyhow!("{}: collision world: {e}", input.name))
}

/// Detects `input`'s cloud as `pick` does, and returns that scene's [`collision_world`].
pub fn perceived_world(input: &PickInput) -> Result<primgrasp_world::World> {
    let seg = primgrasp_segment::SegmentParams::default();
    let shape_params = primgrasp_shape::classify::ShapeParams::default();
    let (scene, _, _) = crate::pipeline::detect(
        &input.cloud,
        Some(&input.camera),
        &seg,
        &shape_params,
        &input.gripper,
    )
    .with_context(|| input.name.clone())?;
    collision_world(input, &scene)
}

/// What `run_pick` found.
pub struct PickOutcome {
    /// The plan.
    pub plan: Option<Plan>,
    /// Every grasp tried, with its outcome.
    pub attempts: Vec<Attempt>,
    /// Detected objects (id, primitive name).
    pub objects: Vec<(usize, String)>,
    /// Stage times, ms: detect, and the pick's own.
    pub detect_ms: f64,
    /// Whole pick (detection included), ms.
    pub total_ms: f64,
    /// The segmentation, for pictures.
    pub scene: primgrasp_segment::TableScene,
    /// The detections, one per object, for pictures.
    pub detections: Vec<crate::report::Detection>,
    /// The objects whose grasps were candidates (all, or the `[target]` one).
    pub candidates: Vec<usize>,
    /// How many candidate grasps those objects have (the feasible ones are this less the
    /// `Rejected` attempts).
    pub candidate_grasps: usize,
}

/// The picture of a pick: the cloud by role, the primitives, every grasp coloured by its
/// outcome (the picked one black), and the robot at the start, pre-grasp and grasp with the
/// tool path.
pub fn pick_drawing(input: &PickInput, out: &PickOutcome) -> primgrasp_viz::Drawing {
    let title = match &out.plan {
        Some(p) => format!(
            "pick {}: object {} with grasp {} ({}), {:.2} s",
            input.name,
            p.object_id,
            p.grasp_index_in_object,
            p.grasp.label,
            p.lift_index as f64 * p.dt
        ),
        None => format!("pick {}: nothing can be picked", input.name),
    };
    let mut d = crate::pictures::scene_drawing(&title, &input.cloud, &out.scene);
    let picked = out
        .plan
        .as_ref()
        .map(|p| (p.object_id, p.grasp_index_in_object));
    crate::pictures::add_detections(
        &mut d,
        &out.scene,
        &out.detections,
        &input.gripper,
        &crate::pictures::GraspStyle::Attempts(&out.attempts, picked, &out.candidates),
    );
    match &out.plan {
        Some(p) => crate::pictures::add_plan(&mut d, &input.robot, &input.start, p),
        None => {
            d.add_robot(
                &input.robot,
                &input.start,
                primgrasp_viz::palette::ROBOT_START,
            );
            d.legend_entry(primgrasp_viz::palette::ROBOT_START, "robot: start");
        }
    }
    d
}

/// One line on the friction the planned grasp needs where the trajectory executes it, against
/// the design friction that ranks grasps ([`PickParams::design_friction`]'s default).
pub fn friction_note(plan: &Plan) -> String {
    let design = PickParams::default().design_friction;
    let mu = plan.executed_mu_required;
    if mu.is_nan() {
        return "friction: the grasp as executed has no friction score".into();
    }
    if mu.is_infinite() {
        return "friction: the grasp as executed cannot hold at any friction by its score: \
                expect it to slip"
            .into();
    }
    let nominal = plan.grasp.mu_required;
    let at = if nominal.is_infinite() {
        " (no friction holds it at its nominal pose)".to_string()
    } else if (mu - nominal).abs() > 0.005 {
        format!(" ({nominal:.2} at its nominal pose)")
    } else {
        String::new()
    };
    if mu <= design {
        format!("friction: the grasp as executed needs μ {mu:.2}{at}, within the design μ {design}")
    } else {
        format!(
            "friction: the grasp as executed needs μ {mu:.2}{at}, above the design μ {design}: \
             it may slip"
        )
    }
}

/// Detect, check feasibility, plan. Fails at once, saying why, where OMPL cannot be loaded.
pub fn run_pick(input: &PickInput, quiet: bool) -> Result<PickOutcome> {
    // Where OMPL cannot be loaded, one error before any work (not a failed transit per grasp).
    primgrasp_ompl_sys::load()?;
    let t = Instant::now();
    let seg = primgrasp_segment::SegmentParams::default();
    let shape_params = primgrasp_shape::classify::ShapeParams::default();
    let (scene, det, _) = crate::pipeline::detect(
        &input.cloud,
        Some(&input.camera),
        &seg,
        &shape_params,
        &input.gripper,
    )
    .with_context(|| input.name.clone())?;
    let detect_ms = t.elapsed().as_secs_f64() * 1e3;
    if !quiet {
        eprintln!(
            "detect: {} objects ({detect_ms:.1} ms)",
            scene.objects.len()
        );
    }
    let fparams = FeasibilityParams {
        seed: input.seed,
        clearance: input.clearance,
        ..FeasibilityParams::default()
    };
    let world = collision_world(input, &scene)?;
    let checker = Checker::new(&input.robot, world, input.gripper, fparams);
    let target = input.target.map(|[x, y]| {
        scene
            .objects
            .iter()
            .min_by(|a, b| {
                let d = |c: &Point3<f64>| (c.x - x).hypot(c.y - y);
                d(&a.centroid).total_cmp(&d(&b.centroid))
            })
            .map(|o| o.id)
    });
    let mut objects = Vec::new();
    // Ground-truth grasps: the analytic shape of the scene object nearest each detected one.
    let cam = Point3::from(input.camera.translation.vector);
    let truth: Vec<Option<(Shape, Vec<Grasp>)>> = scene
        .objects
        .iter()
        .map(|o| match &input.grasp_source {
            GraspSource::Detected => None,
            GraspSource::GroundTruth(t) => t
                .iter()
                .min_by(|a, b| {
                    let d = |t: &primgrasp_synth::ObjectTruth| {
                        (Point3::from(t.visible_centroid) - o.centroid).norm()
                    };
                    d(a).total_cmp(&d(b))
                })
                .and_then(|t| crate::eval::analytic_shape(t, &cam))
                .map(|s| {
                    let g = primgrasp_grasp::grasps(&s, &input.gripper);
                    (s, g)
                }),
        })
        .collect();
    let mut cands: Vec<(usize, &Shape, &[Grasp])> = Vec::new();
    for ((o, d), t) in scene.objects.iter().zip(&det).zip(&truth) {
        let sg = match (t, d) {
            (Some((s, g)), _) => Some((s, g)),
            (None, Ok((s, g))) => Some((s, g)),
            (None, Err(_)) => None,
        };
        if let Some((s, g)) = sg {
            objects.push((o.id, s.kind.name().to_string()));
            if target.is_none() || target == Some(Some(o.id)) {
                cands.push((o.id, s, g.as_slice()));
            }
        }
    }
    let spinner = crate::progress::Progress::spinner(
        &format!(
            "planning: {} grasps, RRT-Connect budget {:.1} s per query",
            cands.iter().map(|c| c.2.len()).sum::<usize>(),
            input.params.plan_time
        ),
        quiet,
    );
    let candidates: Vec<usize> = cands.iter().map(|c| c.0).collect();
    let candidate_grasps = cands.iter().map(|c| c.2.len()).sum();
    // One seed for the IK samples (feasibility) and the planners.
    let params = PickParams {
        seed: input.seed,
        ..input.params
    };
    let (plan, attempts) = pick(&checker, &cands, &input.start, &params);
    spinner.finish();
    if !quiet {
        if let Some(p) = &plan {
            let tm = p.times;
            eprintln!("feasibility: {:.1} ms", tm.feasibility_ms);
            eprintln!(
                "rrt-connect: {:.1} ms ({} waypoints, {} checks)",
                tm.rrt_ms, p.rrt_waypoints, p.rrt_checks
            );
            eprintln!("approach + lift: {:.1} ms", tm.cartesian_ms);
            eprintln!(
                "smoothing + timing + validation: {:.1} ms ({})",
                tm.smoothing_ms,
                if p.smoothed {
                    "QP kept"
                } else {
                    "QP collided: reference kept"
                }
            );
        }
    }
    Ok(PickOutcome {
        plan,
        attempts,
        objects,
        detect_ms,
        total_ms: t.elapsed().as_secs_f64() * 1e3,
        scene,
        detections: det,
        candidates,
        candidate_grasps,
    })
}

/// The start configuration: a name, joint values, or Home.
pub fn resolve_start(robot: &Robot, start: Option<&Start>, what: &str) -> Result<Vec<f64>> {
    let q = match start {
        None => robot.named("Home")?,
        Some(Start::Named(n)) => robot.named(n)?,
        Some(Start::Values(v)) => {
            if v.len() != robot.arm.dof() || v.iter().any(|x| !x.is_finite()) {
                bail!(
                    "{what}: need {} finite joint values (rad, {}), got {v:?}",
                    robot.arm.dof(),
                    robot.joint_names.join(", ")
                );
            }
            v.clone()
        }
    };
    // Continuous joints keep the given values (no wrapping): the plan starts exactly there.
    let arm = &robot.arm;
    if let Some(i) = (0..q.len()).find(|&i| !arm.within_limits_at(i, q[i], 1e-9)) {
        bail!(
            "{what}: joint {} ({}) = {} rad is outside its limits [{}, {}] rad",
            i + 1,
            robot.joint_names[i],
            q[i],
            arm.lower[i],
            arm.upper[i]
        );
    }
    Ok(q)
}

/// The inputs of a pick scene file.
pub fn scene_input(path: &Path, seed_override: Option<u64>) -> Result<(PickInput, PickScene)> {
    let s = PickScene::read(path)?;
    let (cloud, camera) = s.cloud()?;
    let robot = s.robot()?;
    let gripper = s.gripper()?;
    let start = resolve_start(
        &robot,
        s.robot.start.as_ref(),
        &format!("{}: robot.start", path.display()),
    )?;
    let mut params = PickParams::default();
    if let Some(t) = s.planner.time_limit {
        if !(t.is_finite() && t > 0.0) {
            bail!(
                "{}: planner.time_limit = {t}: need seconds > 0",
                path.display()
            );
        }
        params.plan_time = t;
    }
    if let Some(r) = s.planner.range {
        params.range = r;
    }
    if let Some(l) = s.planner.lift {
        if !(l.is_finite() && (0.0..0.5).contains(&l)) {
            bail!(
                "{}: planner.lift = {l}: need metres in [0, 0.5)",
                path.display()
            );
        }
        params.lift = l;
    }
    let seed = seed_override.or(s.planner.seed).unwrap_or(0);
    Ok((
        PickInput {
            cloud,
            camera,
            robot,
            gripper,
            start,
            target: s.target.near,
            params,
            seed,
            name: path.display().to_string(),
            grasp_source: GraspSource::Detected,
            clearance: primgrasp_plan::DEFAULT_CLEARANCE_M,
        },
        s,
    ))
}

/// Prints every grasp's outcome.
pub fn print_attempts(out: &PickOutcome) {
    for a in &out.attempts {
        eprintln!(
            "  object {} grasp {} ({}): {}",
            a.object_id, a.grasp_index, a.label, a.outcome
        );
    }
}

/// A plan file read back: the file itself ([`PlanJson`], the type `pick` writes), and what
/// `validate` and `simulate` take from it.
pub struct PlanFile {
    /// The whole file.
    pub json: PlanJson,
    /// Positions, rad.
    pub points: Vec<Vec<f64>>,
    /// Sample period, s.
    pub dt: f64,
    /// Sample at the pre-grasp.
    pub pregrasp_index: usize,
    /// Sample at the grasp.
    pub grasp_index: usize,
    /// The object picked.
    pub object_id: usize,
}

/// Reads `plan.json` back, checking its shape.
pub fn read_plan(path: &Path, robot: &Robot) -> Result<PlanFile> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the plan", path.display()))?;
    parse_plan(&text, path, robot)
}

/// Parses the text of a plan file (`path` names it in messages).
pub fn parse_plan(text: &str, path: &Path, robot: &Robot) -> Result<PlanFile> {
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| anyhow::anyhow!("{}: not JSON: {e}", path.display()))?;
    let names: Vec<String> = serde_json::from_value(v["joint_names"].clone()).map_err(|_| {
        anyhow::anyhow!("{}: joint_names: expected a list of names", path.display())
    })?;
    if names != robot.joint_names {
        bail!(
            "{}: joint_names {names:?} are not the robot's {:?}",
            path.display(),
            robot.joint_names
        );
    }
    // serde_path_to_error names the point and the field: `points[3].positions[1]`.
    let pts: Vec<PointJson> =
        serde_path_to_error::deserialize(v["points"].clone()).map_err(|e| {
            let at = e.path().to_string();
            let at = if at == "." { String::new() } else { at };
            anyhow::anyhow!("{}: points{at}: {}", path.display(), e.inner())
        })?;
    if pts.len() < 2 {
        bail!(
            "{}: points: a trajectory needs at least 2 points",
            path.display()
        );
    }
    let dt = pts[1].time_from_start - pts[0].time_from_start;
    if dt.is_nan() || dt <= 0.0 {
        bail!(
            "{}: points[1].time_from_start must be after points[0]'s",
            path.display()
        );
    }
    for (i, p) in pts.iter().enumerate() {
        if (p.time_from_start - i as f64 * dt).abs() > 1e-6 {
            bail!(
                "{}: points[{i}].time_from_start = {}: validate expects a fixed rate ({dt} s)",
                path.display(),
                p.time_from_start
            );
        }
        if p.positions.len() != names.len() || p.positions.iter().any(|x| !x.is_finite()) {
            bail!(
                "{}: points[{i}].positions: need {} finite values",
                path.display(),
                names.len()
            );
        }
    }
    let idx = |k: &str| -> Result<usize> {
        v[k].as_u64()
            .map(|x| x as usize)
            .with_context(|| format!("{}: {k}: expected an index", path.display()))
    };
    let object = v["grasp"]["object_id"]
        .as_u64()
        .with_context(|| format!("{}: grasp.object_id: expected an object id", path.display()))?
        as usize;
    let (pregrasp_index, grasp_index) = (idx("pregrasp_index")?, idx("grasp_index")?);
    idx("lift_index")?;
    let json: PlanJson = serde_json::from_value(v)
        .map_err(|e| anyhow::anyhow!("{}: not a plan file: {e}", path.display()))?;
    Ok(PlanFile {
        points: pts.into_iter().map(|p| p.positions).collect(),
        dt,
        pregrasp_index,
        grasp_index,
        object_id: object,
        json,
    })
}

/// Validates a plan file against a scene's world.
pub fn run_validate(input: &PickInput, plan_path: &Path) -> Result<Vec<String>> {
    let f = read_plan(plan_path, &input.robot)?;
    validate_plan(input, &f)
}

/// Validates a plan read back against the world detected in `input`'s cloud with the
/// independent validator ([`crate::validate`], at its default margin): every problem found, one
/// sentence each (empty: valid).
pub fn validate_plan(input: &PickInput, f: &PlanFile) -> Result<Vec<String>> {
    Ok(crate::validate::validate_file(input, f, crate::validate::DEFAULT_MARGIN_M)?.problems)
}

/// A TOML parser's error as one line: `line L, column C: what is wrong`.
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    primgrasp_cloud::textpos::at_span(text, e.span(), e.message())
}
