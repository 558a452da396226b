//! The `primgrasp` command line.
use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use primgrasp::input::{load_cloud_and_pose, parse_numbers};
use primgrasp::pictures::VizArgs;
use primgrasp::report::SegmentJson;
use primgrasp_cloud::filters::MlsParams;
use primgrasp_cloud::frames::pose_to_xyz_xyzw;
use primgrasp_cloud::pcd::{write_pcd, DataFormat};
use primgrasp_segment::cluster::ClusterMethod;
use primgrasp_segment::{segment, SegmentParams};
use primgrasp_synth::{render, SceneSpec};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "primgrasp",
    version,
    about = "Tabletop perception and grasp planning for the Kinova MICO (Jain & Argall, ICRA 2016)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
    /// No progress bars or progress lines (results and errors are still printed).
    #[arg(long, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Cmd {
    /// Find the support plane and the objects on it (paper §III).
    Segment(SegmentArgs),
    /// Segment, fit shape primitives and generate grasps (paper §IV).
    Detect(DetectArgs),
    /// Evaluations on synthetic ground truth.
    Eval {
        #[command(subcommand)]
        what: EvalCmd,
    },
    /// Render a synthetic Kinect-like scan with ground truth.
    Synth(SynthArgs),
    /// Render the built-in default scene and run the pipeline on it.
    Demo {
        /// Built-in scene.
        #[arg(long, default_value = "default")]
        builtin: String,
        /// Noise seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Inverse kinematics of the tool link to poses in the base frame.
    Ik(IkArgs),
    /// Detect grasps, then give each a feasibility verdict with a reason (reach, IK into its
    /// TSR, collisions at the grasp and the pre-grasp).
    Feasible(FeasibleArgs),
    /// Plan a pick: detect, feasibility, RRT-Connect to the pre-grasp, approach, close, lift,
    /// smoothing and validation; write a JointTrajectory-shaped plan.json.
    Pick(PickArgs),
    /// Re-check a plan file independently: limits, velocities, accelerations and collisions.
    Validate(ValidateArgs),
    /// Replay a pick in physics (rapier3d) on a scene file's ground truth: does the object come
    /// up? Plans first when no plan is given.
    Simulate(SimulateArgs),
    /// Which grasp is the operator heading for? Track a teleoperation log (paper §V).
    Intent {
        /// `detect --json` output with the candidate grasps.
        #[arg(long)]
        grasps: PathBuf,
        /// CSV with a header and columns t,x,y,z,qx,qy,qz,qw (base frame; s, m, quaternion x y z w).
        #[arg(long)]
        poses: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Tracker.
        #[arg(long, value_enum, default_value_t = IntentMode::Bayes)]
        mode: IntentMode,
    },
    /// Time the pipeline's stages and print a table of medians.
    Bench(primgrasp::bench::BenchArgs),
    /// Draw a scene file: a synthetic scene (scenes/*.toml) detected, or a pick scene
    /// (scenes/pick/*.toml) detected and planned.
    Render(RenderArgs),
}

#[derive(Args)]
struct RenderArgs {
    /// The scene file.
    scene: PathBuf,
    #[command(flatten)]
    viz: VizArgs,
    /// Seed of a synthetic scene's noise (pick scenes carry their own).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Args)]
struct PickSource {
    /// A pick scene file (scenes/pick/*.toml).
    scene: Option<PathBuf>,
    /// Instead of a scene: a cloud (.pcd, .ply, or a PointCloud2 message of a ROS recording:
    /// .mcap, ROS 1 .bag, ROS 2 .db3 or bag folder), with --camera-pose.
    #[arg(long)]
    cloud: Option<PathBuf>,
    /// The PointCloud2 topic of a recorded --cloud (needed when it has more than one).
    #[arg(long, requires = "cloud")]
    topic: Option<String>,
    /// Which message of that topic, counting from 0 in recorded order.
    #[arg(long, default_value_t = 0)]
    message: usize,
    /// base_from_camera for --cloud: x,y,z,qx,qy,qz,qw; or `tf` (`tf:FRAME`) for a recording: from
    /// its /tf_static and /tf, the robot's base link (FRAME) ← the cloud's frame at its stamp.
    #[arg(long, allow_hyphen_values = true)]
    camera_pose: Option<String>,
    /// Start configuration q1,…,q6 (rad) or a [named] one (default: the scene's, else Home).
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Robot folder (with --cloud).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Seed (OMPL's process seed and every IK seed); default: the scene's, else 0.
    #[arg(long)]
    seed: Option<u64>,
    /// How deep the fingertips close past the grasped surface: to the primitive's widest
    /// section (default), or the paper's min(half the depth, 3 cm).
    #[arg(long, value_enum, default_value_t = GraspDepth::Widest)]
    grasp_depth: GraspDepth,
    /// Hold the arm still this long for the close, s (default: as long as robot.toml's
    /// [gripper] implies for the grasp's width: finger travel at the finger speed, plus settle).
    #[arg(long)]
    close_time: Option<f64>,
    /// Grasp order: those that hold at μ = 0.3 first, then nearest pre-grasp (default); or
    /// nearest pre-grasp alone (the order before the robustness score).
    #[arg(long, value_enum, default_value_t = Rank::Robustness)]
    rank: Rank,
    /// Factor on the URDF's joint velocity limits for the timing, in (0, 1] (MoveIt's MICO
    /// configuration runs at 0.35 rad/s against the URDF's 0.628: 0.557).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    velocity_scale: f64,
    /// The distance every link keeps from the table and the objects while planning (but the
    /// fingers from the target they close on), m; `validate`'s default margin.
    #[arg(long, default_value_t = primgrasp_plan::DEFAULT_CLEARANCE_M, allow_hyphen_values = true)]
    clearance: f64,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum Rank {
    /// Grasps that need μ ≤ 0.3 first, each group nearest pre-grasp first.
    Robustness,
    /// Nearest pre-grasp (joint space) first.
    Distance,
}

impl Rank {
    fn design_friction(self) -> f64 {
        match self {
            Rank::Robustness => primgrasp_plan::PickParams::default().design_friction,
            Rank::Distance => 0.0,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum GraspDepth {
    /// To the primitive's widest section, plus a margin, or deeper where that needs less
    /// friction (beyond the paper).
    Widest,
    /// The paper's Tables II–IV: min(half the object's depth, 3 cm) past g_p.
    Paper,
}

impl GraspDepth {
    fn rule(self) -> primgrasp_grasp::DepthRule {
        match self {
            GraspDepth::Widest => primgrasp_grasp::DepthRule::Widest,
            GraspDepth::Paper => primgrasp_grasp::DepthRule::Paper,
        }
    }
}

#[derive(Args)]
struct PickArgs {
    #[command(flatten)]
    source: PickSource,
    /// Write the plan here (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Put stage timings in plan.json's stats (they make the file differ from run to run).
    #[arg(long)]
    timings: bool,
    #[command(flatten)]
    viz: VizArgs,
}

/// The simulator's contact model (README, "The contact model matters").
#[derive(Args, Clone, Copy)]
struct ContactArgs {
    /// Contact stiffness: the natural frequency of rapier's soft contacts, Hz (120: the fingers
    /// sink about 1 mm into a gripped object; 30, rapier's default: 6-8 mm).
    #[arg(long, default_value_t = 120.0, allow_hyphen_values = true)]
    contact_hz: f64,
    /// Solver substeps per physics step until the close.
    #[arg(long, default_value_t = 8)]
    substeps: usize,
    /// Solver substeps per physics step from the close on (the grip converges with 32).
    #[arg(long, default_value_t = 32)]
    grip_substeps: usize,
}

impl ContactArgs {
    fn apply(self, p: &mut primgrasp_sim::SimParams) -> Result<()> {
        p.contact_hz = self.contact_hz;
        p.solver_iterations = self.substeps;
        p.grip_solver_iterations = self.grip_substeps;
        p.check().map_err(|e| anyhow::anyhow!("{e}"))
    }
}

#[derive(Args)]
struct SimulateArgs {
    /// A pick scene with [cloud] synth = …, or a synthetic scene (scenes/*.toml).
    scene: PathBuf,
    /// A plan.json for this scene (default: plan one with `pick`).
    plan: Option<PathBuf>,
    /// Coulomb friction μ on every contact.
    #[arg(long, default_value_t = 0.6, allow_hyphen_values = true)]
    friction: f64,
    /// Factor on every object's mass.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    mass_scale: f64,
    #[command(flatten)]
    contact: ContactArgs,
    /// Seed of the scan's noise and of planning (default: the scene's, else 0).
    #[arg(long)]
    seed: Option<u64>,
    /// How deep the fingertips close past the grasped surface, when planning.
    #[arg(long, value_enum, default_value_t = GraspDepth::Widest)]
    grasp_depth: GraspDepth,
    /// Hold the arm still this long for the close when planning, s (default: robot.toml's).
    #[arg(long)]
    close_time: Option<f64>,
    /// Grasp order when planning.
    #[arg(long, value_enum, default_value_t = Rank::Robustness)]
    rank: Rank,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Write the replay frame by frame as CSV (every 50 ms: the finger joints, the tool's and
    /// the target's poses in the base frame, the target in the tool frame and its tilt), to see
    /// how a grasp slips.
    #[arg(long, value_name = "FILE.csv")]
    trace: Option<PathBuf>,
    #[command(flatten)]
    viz: VizArgs,
}

#[derive(Args)]
struct ValidateArgs {
    #[command(flatten)]
    source: PickSource,
    /// The plan file (`validate SCENE.toml plan.json`, or `validate --cloud … plan.json`).
    plan: Option<PathBuf>,
    /// Safety margin, m: every link keeps at least this from the table and the objects along
    /// the whole motion (the continuous-time bound between samples included).
    #[arg(long, default_value_t = primgrasp::validate::DEFAULT_MARGIN_M, allow_hyphen_values = true)]
    margin: f64,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct IkArgs {
    /// Tool pose in the base frame: x,y,z,qx,qy,qz,qw (m; quaternion x y z w).
    #[arg(long, allow_hyphen_values = true)]
    pose: Option<String>,
    /// A JSON array of [x, y, z, qx, qy, qz, qw] tool poses.
    #[arg(long)]
    poses: Option<PathBuf>,
    /// Robot folder with robot.toml; default robots/mico, else the built-in MICO.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Distinct solutions wanted per pose (the first is `solutions`, all are `all_solutions`).
    #[arg(long, default_value_t = 1)]
    count: usize,
    /// Time budget per pose, ms.
    #[arg(long, default_value_t = 5.0)]
    budget_ms: f64,
    /// Seed of the random restarts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Args)]
struct FeasibleArgs {
    #[command(flatten)]
    input: CloudArgs,
    #[command(flatten)]
    params: SegParamArgs,
    #[command(flatten)]
    shape: ShapeArgs,
    /// Print JSON: `detect`'s, with a `feasibility` object on every grasp.
    #[arg(long)]
    json: bool,
    /// Wall-clock safety net per grasp, ms (the search is bounded by solve and restart counts,
    /// so verdicts depend only on the seed unless this cuts a search short).
    #[arg(long, default_value_t = 500.0)]
    budget_ms: f64,
    /// Pre-grasp offset back along the approach, m.
    #[arg(long, default_value_t = 0.10)]
    pregrasp: f64,
    /// Seed of every random step of the check.
    #[arg(long, default_value_t = 0)]
    ik_seed: u64,
    #[command(flatten)]
    viz: VizArgs,
}

#[derive(Args)]
struct CloudArgs {
    /// The cloud: .pcd, .ply, a ROS recording (a sensor_msgs/PointCloud2 message of an .mcap, a
    /// ROS 1 .bag, a ROS 2 .db3 or bag folder), or a 16-bit depth .png (with --intrinsics).
    cloud: PathBuf,
    /// The PointCloud2 topic of a recording (needed when it has more than one).
    #[arg(long)]
    topic: Option<String>,
    /// Which message of that topic, counting from 0 in recorded order.
    #[arg(long, default_value_t = 0)]
    message: usize,
    /// Camera pose in the robot base frame: x,y,z,qx,qy,qz,qw (m; quaternion x y z w); or `tf`
    /// (`tf:FRAME`) for a recording: from its /tf_static and /tf, the robot's base link (or
    /// FRAME) ← the cloud's header.frame_id at its stamp. Without it a gravity-aligned frame is
    /// estimated from the support plane.
    #[arg(long, allow_hyphen_values = true)]
    camera_pose: Option<String>,
    /// Pinhole intrinsics of a depth PNG: fx,fy,cx,cy (pixels).
    #[arg(long)]
    intrinsics: Option<String>,
    /// Metres per depth-PNG unit (0.001 for millimetres).
    #[arg(long, default_value_t = 0.001)]
    depth_scale: f64,
}

impl CloudArgs {
    fn pick(&self) -> primgrasp::input::Pick<'_> {
        primgrasp::input::Pick {
            topic: self.topic.as_deref(),
            index: self.message,
        }
    }
}

/// Overrides of the segmentation parameters; each defaults to `SegmentParams::default()`
/// (README, "Parameters").
#[derive(Args)]
struct SegParamArgs {
    /// Camera depth range kept, m: MIN,MAX [default: 0.4,1.6].
    #[arg(long, allow_hyphen_values = true)]
    depth_range: Option<String>,
    /// Plane RANSAC inlier distance, m [default: 0.01].
    #[arg(long, allow_negative_numbers = true)]
    plane_dist: Option<f64>,
    /// Greatest tilt of the support plane from base z with --camera-pose, degrees [default: 15].
    #[arg(long, allow_negative_numbers = true)]
    max_tilt_deg: Option<f64>,
    /// Height band above the plane, m: MIN,MAX [default: 0.01,0.5].
    #[arg(long, allow_hyphen_values = true)]
    height_band: Option<String>,
    /// Euclidean cluster tolerance, m [default: 0.0125].
    #[arg(long, allow_negative_numbers = true)]
    cluster_tol: Option<f64>,
    /// Smallest cluster, points [default: 100].
    #[arg(long)]
    min_cluster: Option<usize>,
    /// Clustering method [default: fast].
    #[arg(long, value_enum)]
    cluster_method: Option<Method>,
    /// Voxel leaf for outlier removal and MLS, m; 0 filters every point, as PCL [default: 0.005].
    #[arg(long, allow_negative_numbers = true)]
    voxel: Option<f64>,
    /// Radius outlier removal radius, m [default: 0.01].
    #[arg(long, allow_negative_numbers = true)]
    ror_radius: Option<f64>,
    /// Radius outlier removal: fewest other points within the radius [default: 5].
    #[arg(long)]
    ror_min: Option<usize>,
    /// MLS search radius, m; 0 turns smoothing off [default: 0.015].
    #[arg(long, allow_negative_numbers = true)]
    mls_radius: Option<f64>,
    /// MLS polynomial order [default: 2].
    #[arg(long)]
    mls_order: Option<usize>,
    /// RANSAC seed [default: 12345, PCL's].
    #[arg(long)]
    seed: Option<u64>,
    /// Keep a cluster that is one object standing on another whole, as the paper's Euclidean
    /// clustering does (by default it is split at the lower object's top).
    #[arg(long)]
    no_split_stacked: bool,
    /// Keep clusters of touching objects whole, as the paper's Euclidean clustering does (by
    /// default each is split at the concave creases between its objects: LCCP's idea on the
    /// voxels).
    #[arg(long)]
    no_split_concave: bool,
    /// The concave split cuts creases whose local normals differ by more than this, degrees.
    #[arg(long, conflicts_with = "no_split_concave")]
    concave_crease_deg: Option<f64>,
    /// The concave split's neighbour radius between voxels (and of their local normals), m.
    #[arg(long, conflicts_with = "no_split_concave")]
    concave_radius: Option<f64>,
    /// Each part of a concave split holds at least this fraction of its cluster.
    #[arg(long, conflicts_with = "no_split_concave")]
    concave_min_fraction: Option<f64>,
    /// Depth alone decides the concave creases: colour (when the cloud has it) adds none.
    #[arg(long, conflicts_with = "no_split_concave")]
    no_colour_creases: bool,
    /// A shallow concave edge with a colour change across it is a crease from this angle
    /// between its normals on, degrees.
    #[arg(long, conflicts_with_all = ["no_split_concave", "no_colour_creases"])]
    colour_crease_deg: Option<f64>,
    /// ... and from this colour difference across it (CIE76 ΔE, lightness at half weight).
    #[arg(long, conflicts_with_all = ["no_split_concave", "no_colour_creases"])]
    colour_delta_e: Option<f64>,
    /// Keep apart the parts of one object seen in two pieces (by default they are joined: the
    /// two sides of an object seen past a nearer one, and a bowl's near outer and far inner
    /// wall).
    #[arg(long)]
    no_join_parts: bool,
    /// Join past an occluder only along image rows and columns, not also along the line
    /// between the two parts (which finds an object lying diagonally in the image).
    #[arg(long, conflicts_with = "no_join_parts")]
    no_join_along: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum Method {
    /// Image-space union plus a cell grid (same clusters as kdtree, faster).
    Fast,
    /// PCL's region growing over a KD-tree.
    Kdtree,
}

impl SegParamArgs {
    fn params(&self) -> Result<SegmentParams> {
        let mut p = SegmentParams::default();
        if let Some(d) = &self.depth_range {
            let d = parse_numbers("--depth-range", d, 2)?;
            (p.depth_min, p.depth_max) = (d[0], d[1]);
        }
        if let Some(h) = &self.height_band {
            let h = parse_numbers("--height-band", h, 2)?;
            (p.height_min, p.height_max) = (h[0], h[1]);
        }
        macro_rules! set {
            ($($arg:ident => $($field:ident).+),*) => { $( if let Some(v) = self.$arg { p.$($field).+ = v; } )* };
        }
        set!(plane_dist => ransac.distance, seed => ransac.seed, max_tilt_deg => max_tilt_deg, cluster_tol => cluster_tolerance,
             min_cluster => min_cluster_size, voxel => voxel_leaf, ror_radius => ror_radius, ror_min => ror_min_neighbors);
        if let Some(m) = self.cluster_method {
            p.cluster_method = match m {
                Method::Fast => ClusterMethod::Fast,
                Method::Kdtree => ClusterMethod::KdTree,
            };
        }
        if let Some(r) = self.mls_radius {
            p.mls = (r > 0.0).then(|| MlsParams::new(r));
        }
        if let (Some(o), Some(m)) = (self.mls_order, p.mls.as_mut()) {
            m.order = o;
        }
        if self.no_split_stacked {
            p.split_stacked = None;
        }
        if self.no_split_concave {
            p.split_concave = None;
        } else {
            let mut c = p.split_concave.unwrap_or_default();
            if let Some(v) = self.concave_crease_deg {
                c.crease_deg = v;
            }
            if let Some(v) = self.concave_radius {
                c.radius = v;
            }
            if let Some(v) = self.concave_min_fraction {
                c.min_fraction = v;
            }
            if self.no_colour_creases {
                c.colour = None;
            } else {
                let mut cc = c.colour.unwrap_or_default();
                if let Some(v) = self.colour_crease_deg {
                    cc.crease_deg = v;
                }
                if let Some(v) = self.colour_delta_e {
                    cc.delta_e = v;
                }
                c.colour = Some(cc);
            }
            p.split_concave = Some(c);
        }
        if self.no_join_parts {
            p.join_parts = None;
        }
        if let (true, Some(j)) = (self.no_join_along, p.join_parts.as_mut()) {
            j.along_parts = false;
        }
        Ok(p)
    }
}

#[derive(Args)]
struct SegmentArgs {
    #[command(flatten)]
    input: CloudArgs,
    #[command(flatten)]
    params: SegParamArgs,
    /// Print JSON (base frame) instead of a summary.
    #[arg(long)]
    json: bool,
    /// Include each object's point indices in the JSON.
    #[arg(long)]
    indices: bool,
    #[command(flatten)]
    viz: VizArgs,
}

#[derive(Args)]
struct DetectArgs {
    #[command(flatten)]
    input: CloudArgs,
    #[command(flatten)]
    params: SegParamArgs,
    #[command(flatten)]
    shape: ShapeArgs,
    /// Print JSON (base frame) instead of a summary.
    #[arg(long)]
    json: bool,
    /// Include each object's point indices in the JSON.
    #[arg(long)]
    indices: bool,
    #[command(flatten)]
    viz: VizArgs,
}

#[derive(Args)]
struct ShapeArgs {
    /// Primitive classifier: the paper's Δ + Table I, or Δ proposing and fit quality deciding.
    #[arg(long, value_enum, default_value_t = ClassifierArg::FitQuality)]
    classifier: ClassifierArg,
    /// Robot folder with robot.toml ([gripper]); default robots/mico, else the built-in MICO figures.
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Keep an object that no one primitive explains whole (by default, two touching objects
    /// that a cylinder and another primitive explain are split).
    #[arg(long)]
    no_split_touching: bool,
    /// Keep a lying cylinder's free fit (by default, a cylinder lying on the table is refitted
    /// touching it, its axis one radius above it).
    #[arg(long)]
    no_lie_on_table: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum ClassifierArg {
    /// Δ and Table I, as the paper.
    Paper,
    /// Δ proposes, fit quality decides.
    FitQuality,
}

impl ShapeArgs {
    fn params(&self) -> primgrasp_shape::classify::ShapeParams {
        primgrasp_shape::classify::ShapeParams {
            classifier: match self.classifier {
                ClassifierArg::Paper => primgrasp_shape::classify::Classifier::Paper,
                ClassifierArg::FitQuality => primgrasp_shape::classify::Classifier::FitQuality,
            },
            split_touching: (!self.no_split_touching)
                .then(primgrasp_shape::split::TouchSplit::default),
            lie_on_table: !self.no_lie_on_table,
            ..Default::default()
        }
    }
}

#[derive(Subcommand)]
enum EvalCmd {
    /// Classify the synthetic household objects in the paper's poses (a Table V).
    Primitives {
        /// Runs per pose configuration.
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// Seed of the noise and placement.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[command(flatten)]
        shape: ShapeArgs,
    },
    /// Grasp success in physics: every view of `eval primitives` (and the YCB meshes) through
    /// detect → pick from Home → simulate, then again with the ground-truth primitive's grasps.
    Grasps {
        /// Runs per pose configuration.
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// Seed of the placement, noise and planning.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Coulomb friction μ on every contact.
        #[arg(long, default_value_t = 0.6, allow_hyphen_values = true)]
        friction: f64,
        /// Factor on every object's mass.
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        mass_scale: f64,
        #[command(flatten)]
        contact: ContactArgs,
        /// How deep the fingertips close past the grasped surface.
        #[arg(long, value_enum, default_value_t = GraspDepth::Widest)]
        grasp_depth: GraspDepth,
        /// Hold the arm still this long for the close, s (default: robot.toml's [gripper]).
        #[arg(long)]
        close_time: Option<f64>,
        /// Grasp order.
        #[arg(long, value_enum, default_value_t = Rank::Robustness)]
        rank: Rank,
        /// Skip the ground-truth-primitive pass.
        #[arg(long)]
        no_ground_truth: bool,
        /// Only the catalogue entries whose name contains this (their views are the full run's).
        #[arg(long)]
        only: Option<String>,
        /// Write every planned view that is not held into this folder as a scene file and
        /// its plan (replay one with `primgrasp simulate DIR/X.toml DIR/X.plan.json`; the
        /// header gives the `synth` command that renders its cloud), and every detected view
        /// that could not be planned as its ground truth and a pick scene file
        /// (`primgrasp pick DIR/X.toml` says why each grasp was rejected).
        #[arg(long, value_name = "DIR")]
        save_misses: Option<PathBuf>,
        /// Print JSON (every view).
        #[arg(long)]
        json: bool,
    },
    /// Segmentation against per-point labels (mOSD's, or `synth`'s): recall and precision at
    /// IoU ≥ 0.5, over- and under-segmentation and the mean IoU, per subset (mOSD's from the
    /// file name: learn 0-16 boxes, 17-24 stacked, 25-32 occluded, 33-44 cylindric).
    Segment {
        /// Labelled clouds, or folders of them (their .pcd files).
        #[arg(required = true, value_name = "CLOUD_OR_DIR")]
        inputs: Vec<PathBuf>,
        /// The subset of clouds whose names are not mOSD's (default: other).
        #[arg(long)]
        subset: Option<String>,
        #[command(flatten)]
        params: Box<SegParamArgs>,
        /// Print JSON (every scene and object, and the table's rows).
        #[arg(long)]
        json: bool,
        /// Also score another segmenter on the same clouds, side by side: a program with
        /// `segment`'s contract (`PROGRAM segment CLOUD --json --indices` printing
        /// `objects[].indices`), such as ../shared/anchors/pcl_lccp's `pcl_lccp`.
        #[arg(long, value_name = "PROGRAM")]
        against: Option<PathBuf>,
    },
    /// Random pick scenes (1-4 catalogue objects, table heights, start states, continuous joints
    /// beyond ±π), every plan checked by the independent validator: planned, invalid (the target
    /// is 0) and each cause of no plan. `./x soak` runs 1000.
    Soak {
        /// Scenes.
        #[arg(long, default_value_t = 50)]
        scenes: usize,
        /// Seed of the first scene (scene k uses seed + k).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The validator's safety margin, m.
        #[arg(long, default_value_t = primgrasp::validate::DEFAULT_MARGIN_M, allow_hyphen_values = true)]
        margin: f64,
        /// The planner's clearance, m (pick's --clearance).
        #[arg(long, default_value_t = primgrasp_plan::DEFAULT_CLEARANCE_M, allow_hyphen_values = true)]
        clearance: f64,
        /// Print JSON (every scene).
        #[arg(long)]
        json: bool,
        /// Also replay every plan in the physics simulator on the scene's ground truth (each
        /// object at its household mass), as `simulate` does, and count the picks held.
        #[arg(long)]
        simulate: bool,
        /// Coulomb friction μ on every contact of the replay (with --simulate).
        #[arg(long, default_value_t = 0.6, allow_hyphen_values = true)]
        friction: f64,
        /// With --simulate: write every plan that is not held into this folder, as its ground
        /// truth, a pick scene file that plans it again, and the plan (replay one with
        /// `primgrasp simulate DIR/soak-S.toml DIR/soak-S.plan.json`); and every scene that
        /// was not planned, as its ground truth and pick scene file (`primgrasp pick
        /// DIR/soak-S.toml` says why).
        #[arg(long, value_name = "DIR", requires = "simulate")]
        save_misses: Option<PathBuf>,
    },
    /// Shared-control intent against a simulated joystick operator (paper §V, Table VI).
    Intent {
        /// Seeds per built-in scene.
        #[arg(long, default_value_t = 3)]
        trials: usize,
        /// Seed of the scans and the operator.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum IntentMode {
    /// Recursive Bayesian filter, Boltzmann likelihood (default).
    Bayes,
    /// The paper's memoryless weighted score.
    Paper,
}

#[derive(Args)]
struct SynthArgs {
    /// A scene file (TOML); see scenes/ for examples.
    scene: Option<PathBuf>,
    /// A built-in scene instead of a file: default, mug, primitives.
    #[arg(long, conflicts_with = "scene")]
    builtin: Option<String>,
    /// Output cloud (.pcd, organized, camera frame, with labels).
    #[arg(long)]
    out: PathBuf,
    /// Ground-truth JSON output.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Noise seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// PCD encoding.
    #[arg(long, value_enum, default_value_t = Encoding::Binary)]
    format: Encoding,
}

#[derive(Clone, Copy, ValueEnum)]
enum Encoding {
    Ascii,
    Binary,
    BinaryCompressed,
}

/// A closed pipe on stdout (`primgrasp detect scan.pcd | head`) ends the process quietly with
/// the status a shell reports for SIGPIPE, as Unix tools do, instead of `println!`'s panic.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() {
    quiet_on_broken_pipe();
    let cli = Cli::parse();
    let quiet = cli.quiet;
    let r = match cli.cmd {
        Cmd::Segment(a) => run_segment(a, quiet),
        Cmd::Synth(a) => run_synth(a),
        Cmd::Detect(a) => run_detect(a, quiet),
        Cmd::Eval { what } => run_eval(what, quiet),
        Cmd::Demo { builtin, seed } => run_demo(&builtin, seed),
        Cmd::Ik(a) => primgrasp::robotcmd::run_ik(
            a.pose.as_deref(),
            a.poses.as_deref(),
            a.robot.as_deref(),
            a.json,
            a.count,
            a.budget_ms,
            a.seed,
        ),
        Cmd::Feasible(a) => run_feasible(a, quiet),
        Cmd::Pick(a) => run_pick(a, quiet),
        Cmd::Render(a) => run_render(a, quiet),
        Cmd::Intent {
            grasps,
            poses,
            json,
            mode,
        } => primgrasp::intentcmd::run_intent(
            &grasps,
            &poses,
            json,
            match mode {
                IntentMode::Bayes => primgrasp_grasp::intent::Mode::Bayes,
                IntentMode::Paper => primgrasp_grasp::intent::Mode::Paper,
            },
        ),
        Cmd::Validate(a) => run_validate(a),
        Cmd::Simulate(a) => run_simulate(a, quiet),
        Cmd::Bench(a) => primgrasp::bench::run(a, quiet),
    };
    if let Err(e) = r {
        eprintln!("error: {}", primgrasp::error_sentence(&e));
        std::process::exit(1);
    }
}

fn run_segment(a: SegmentArgs, quiet: bool) -> Result<()> {
    let params = a.params.params()?;
    a.viz.check()?;
    let t = Instant::now();
    let (cloud, pose) = load_cloud_and_pose(
        &a.input.cloud,
        a.input.intrinsics.as_deref(),
        a.input.depth_scale,
        a.input.pick(),
        a.input.camera_pose.as_deref(),
        None,
    )?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let scene = segment(&cloud, pose.as_ref(), &params)
        .with_context(|| a.input.cloud.display().to_string())?;
    if a.viz.wanted() {
        let name = a.input.cloud.display().to_string();
        let d = primgrasp::pictures::scene_drawing(
            &format!("segment {name}: {} objects", scene.objects.len()),
            &cloud,
            &scene,
        );
        a.viz.write(&d, quiet || a.json)?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&SegmentJson::new(&scene, a.indices, load_ms))?
        );
    } else {
        print_scene(&a.input.cloud.display().to_string(), &scene, load_ms);
    }
    Ok(())
}

fn run_detect(a: DetectArgs, quiet: bool) -> Result<()> {
    let params = a.params.params()?;
    a.viz.check()?;
    let shape = a.shape.params();
    let gripper = primgrasp::pipeline::load_gripper(a.shape.robot.as_deref())?;
    let t = Instant::now();
    let (cloud, pose) = load_cloud_and_pose(
        &a.input.cloud,
        a.input.intrinsics.as_deref(),
        a.input.depth_scale,
        a.input.pick(),
        a.input.camera_pose.as_deref(),
        a.shape.robot.as_deref(),
    )?;
    let load_ms = t.elapsed().as_secs_f64() * 1e3;
    let (scene, det, detect_ms) =
        primgrasp::pipeline::detect(&cloud, pose.as_ref(), &params, &shape, &gripper)
            .with_context(|| a.input.cloud.display().to_string())?;
    if a.viz.wanted() {
        let name = a.input.cloud.display().to_string();
        let d = primgrasp::pictures::detect_drawing(
            &format!("detect {name}: {} objects", scene.objects.len()),
            &cloud,
            &scene,
            &det,
            &gripper,
        );
        a.viz.write(&d, quiet || a.json)?;
    }
    if a.json {
        let j = primgrasp::pipeline::detect_json(&scene, &det, a.indices, load_ms, detect_ms);
        println!("{}", serde_json::to_string(&j)?);
        return Ok(());
    }
    print_scene(&a.input.cloud.display().to_string(), &scene, load_ms);
    for (o, d) in scene.objects.iter().zip(&det) {
        match d {
            Ok((s, grasps)) => {
                println!(
                    "  object {}: {} (Δ = {:.2}, Table I: {}), {} grasps",
                    o.id,
                    s.kind.name(),
                    s.delta,
                    s.table_one.name(),
                    grasps.len()
                );
                for g in grasps {
                    let x = primgrasp_cloud::frames::pose_to_xyz_xyzw(&g.base_from_tool);
                    println!("    {:5} {:22} at ({:.3}, {:.3}, {:.3}) m, q xyzw ({:.3}, {:.3}, {:.3}, {:.3})", g.kind.name(), g.label, x[0], x[1], x[2], x[3], x[4], x[5], x[6]);
                }
            }
            Err(e) => println!("  object {}: {e}", o.id),
        }
    }
    println!("detection: {detect_ms:.1} ms");
    Ok(())
}

fn pick_input(s: &PickSource) -> Result<primgrasp::pickcmd::PickInput> {
    use primgrasp::pickcmd::{resolve_start, scene_input, Start};
    let mut input = match (&s.scene, &s.cloud) {
        (Some(_), Some(_)) => anyhow::bail!("give a pick scene file or --cloud, not both"),
        (Some(p), _) => scene_input(p, s.seed)?.0,
        (None, Some(c)) => {
            let pick = primgrasp::input::Pick {
                topic: s.topic.as_deref(),
                index: s.message,
            };
            let (cloud, camera) = load_cloud_and_pose(
                c,
                None,
                0.001,
                pick,
                s.camera_pose.as_deref(),
                s.robot.as_deref(),
            )?;
            let camera = camera.context(
                "--cloud needs --camera-pose x,y,z,qx,qy,qz,qw (base_from_camera), or --camera-pose tf for a recording with the camera's /tf",
            )?;
            let robot = primgrasp::robotcmd::load_robot(s.robot.as_deref())?;
            let gripper = primgrasp::pipeline::load_gripper(s.robot.as_deref())?;
            let start = resolve_start(&robot, None, "start")?;
            primgrasp::pickcmd::PickInput {
                cloud,
                camera,
                robot,
                gripper,
                start,
                target: None,
                params: Default::default(),
                seed: s.seed.unwrap_or(0),
                name: c.display().to_string(),
                grasp_source: primgrasp::pickcmd::GraspSource::Detected,
                clearance: primgrasp_plan::DEFAULT_CLEARANCE_M,
            }
        }
        (None, None) => anyhow::bail!("give a pick scene file, or --cloud FILE --camera-pose …"),
    };
    if let Some(st) = &s.start {
        let start = if st.contains(',') {
            Start::Values(parse_numbers("--start", st, input.robot.arm.dof())?)
        } else {
            Start::Named(st.clone())
        };
        input.start = resolve_start(&input.robot, Some(&start), "--start")?;
    }
    input.gripper.depth_rule = s.grasp_depth.rule();
    input.params.design_friction = s.rank.design_friction();
    if !(s.velocity_scale > 0.0 && s.velocity_scale <= 1.0) {
        anyhow::bail!(
            "--velocity-scale {}: need a factor in (0, 1] of the URDF's velocity limits",
            s.velocity_scale
        );
    }
    input.params.velocity_scale = s.velocity_scale;
    if !(s.clearance.is_finite() && (0.0..=0.1).contains(&s.clearance)) {
        anyhow::bail!(
            "--clearance {}: need a distance in metres in [0, 0.1]",
            s.clearance
        );
    }
    input.clearance = s.clearance;
    if let Some(t) = s.close_time {
        if !(t.is_finite() && (0.0..=30.0).contains(&t)) {
            anyhow::bail!("--close-time {t}: need seconds in [0, 30]");
        }
        input.params.close_time = Some(t);
    }
    Ok(input)
}

/// OMPL's log level (warnings) and process seed for a pick with `seed`. OMPL refuses seed 0;
/// seeds are taken modulo 2³² − 1, plus one. Loads OMPL first: where it cannot be, the error
/// says why before any planning starts.
fn seed_ompl(seed: u64) -> Result<()> {
    primgrasp_ompl_sys::load()?;
    primgrasp_ompl_sys::set_log_level(primgrasp_ompl_sys::log::WARN);
    let ompl_seed = (seed % u64::from(u32::MAX)) as u32 + 1;
    if !primgrasp_ompl_sys::set_seed(ompl_seed) {
        eprintln!(
            "warning: OMPL's random generator already existed; --seed {seed} cannot take effect"
        );
    }
    Ok(())
}

fn run_pick(a: PickArgs, quiet: bool) -> Result<()> {
    a.viz.check()?;
    let input = pick_input(&a.source)?;
    seed_ompl(input.seed)?;
    let t = Instant::now();
    let out = primgrasp::pickcmd::run_pick(&input, quiet)?;
    let pick_ms = t.elapsed().as_secs_f64() * 1e3;
    if a.viz.wanted() {
        let d = primgrasp::pickcmd::pick_drawing(&input, &out);
        a.viz.write(&d, quiet)?;
    }
    let Some(plan) = &out.plan else {
        primgrasp::pickcmd::print_attempts(&out);
        anyhow::bail!(
            "{}: nothing can be picked ({} grasps of {} objects tried; reasons above)",
            input.name,
            out.attempts.len(),
            out.objects.len()
        );
    };
    let json = primgrasp::pickcmd::plan_json(&input.robot, plan, a.timings);
    if !quiet {
        primgrasp::pickcmd::print_attempts(&out);
        let g = &plan.grasp;
        println!(
            "picked object {} ({}) with grasp {} ({}): {} points, {:.2} s; pick {:.1} ms (detect {:.1} ms)",
            plan.object_id,
            out.objects.iter().find(|o| o.0 == plan.object_id).map_or("?", |o| o.1.as_str()),
            plan.grasp_index_in_object,
            g.label,
            plan.points.len(),
            plan.lift_index as f64 * plan.dt,
            pick_ms,
            out.detect_ms
        );
        println!("{}", primgrasp::pickcmd::friction_note(plan));
    }
    if let Some(p) = &a.out {
        primgrasp_cloud::io::write_atomic(p, serde_json::to_string(&json)?.as_bytes())?;
        if !quiet {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

fn run_simulate(a: SimulateArgs, quiet: bool) -> Result<()> {
    use primgrasp::simcmd;
    a.viz.check()?;
    if let Some(p) = &a.trace {
        primgrasp::pictures::check_folder(p)?;
    }
    let mut setup = simcmd::sim_setup(&a.scene, a.seed)?;
    setup.input.gripper.depth_rule = a.grasp_depth.rule();
    setup.input.params.design_friction = a.rank.design_friction();
    if let Some(t) = a.close_time {
        if !(t.is_finite() && (0.0..=30.0).contains(&t)) {
            anyhow::bail!("--close-time {t}: need seconds in [0, 30]");
        }
        setup.input.params.close_time = Some(t);
    }
    let mut params = simcmd::sim_params(&setup.input, a.friction, a.mass_scale)?;
    a.contact.apply(&mut params)?;
    let hulls =
        primgrasp_sim::LinkHulls::load(&setup.input.robot).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (plan, plan_name) = match &a.plan {
        Some(p) => (
            simcmd::SimPlan::read(p, &setup.input.robot)?,
            p.display().to_string(),
        ),
        None => {
            seed_ompl(setup.input.seed)?;
            let out = primgrasp::pickcmd::run_pick(&setup.input, quiet)?;
            let Some(plan) = &out.plan else {
                primgrasp::pickcmd::print_attempts(&out);
                anyhow::bail!(
                    "{}: nothing can be picked, so nothing to simulate (reasons above)",
                    setup.input.name
                );
            };
            (simcmd::SimPlan::from_plan(plan), "the plan".to_string())
        }
    };
    let scene =
        primgrasp_sim::SimScene::new(&setup.spec, &mut primgrasp_sim::ShapeCache::default())?;
    let t = Instant::now();
    let report = simcmd::simulate(&setup, &scene, &hulls, &plan, &params, &plan_name)?;
    let sim_ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(path) = &a.trace {
        let csv = simcmd::trace_csv(&setup.input.robot, &report);
        primgrasp_cloud::io::write_atomic(path, csv.as_bytes())
            .map_err(|e| anyhow::anyhow!("--trace: {e}"))?;
        if !quiet && !a.json {
            eprintln!("wrote {} ({} frames)", path.display(), report.frames.len());
        }
    }
    if a.viz.wanted() {
        let title = format!(
            "simulate {}: {} ({} grasp), lifted {:.0} mm",
            setup.input.name,
            report.outcome.name(),
            plan.label,
            report.lift_height_m * 1e3
        );
        let d = simcmd::sim_drawing(&setup.input.robot, &hulls, &scene, &report, &title);
        a.viz.write(&d, quiet)?;
    }
    if a.json {
        let j = simcmd::SimJson {
            scene: setup.input.name.clone(),
            report: &report,
            label: &plan.label,
            close_time_s: plan.close_time_s,
            close_duration_s: plan.close_duration_s,
            target_mass_kg: simcmd::target_mass(&scene, report.target, &params),
            params: &params,
        };
        println!("{}", serde_json::to_string(&j)?);
        return Ok(());
    }
    println!(
        "{}: {} — {}",
        setup.input.name,
        report.outcome.name(),
        report.detail
    );
    println!(
        "  target: object {} ({:.3} kg), {} grasp; lift height {:.1} mm; grip at the lift start {:.1} N and {:.1} N (fingers {:.1} mm deep); slip {:.1} mm",
        report.target,
        simcmd::target_mass(&scene, report.target, &params),
        plan.label,
        report.lift_height_m * 1e3,
        report.grip_force_n[0],
        report.grip_force_n[1],
        report.finger_penetration_m * 1e3,
        report.slip_m * 1e3
    );
    if !quiet {
        println!(
            "  μ = {}, masses × {}, contacts {} Hz with {} substeps ({} from the close), finger torque {} N·m at {} rad/s; {:.1} s simulated in {sim_ms:.0} ms",
            params.friction,
            params.mass_scale,
            params.contact_hz,
            params.solver_iterations,
            params.grip_solver_iterations,
            params.finger_torque_nm,
            params.finger_speed_rad_s,
            report.duration_s
        );
    }
    Ok(())
}

fn run_validate(mut a: ValidateArgs) -> Result<()> {
    let plan = match (a.plan.take(), &a.source.cloud) {
        (Some(p), _) => p,
        (None, Some(_)) => a.source.scene.take().context("give the plan file")?,
        (None, None) => anyhow::bail!("usage: primgrasp validate SCENE.toml plan.json"),
    };
    if !(a.margin.is_finite() && (0.0..1.0).contains(&a.margin)) {
        anyhow::bail!(
            "--margin {}: need a safety margin in metres in [0, 1)",
            a.margin
        );
    }
    let input = pick_input(&a.source)?;
    let f = primgrasp::pickcmd::read_plan(&plan, &input.robot)?;
    let r = primgrasp::validate::validate_file(&input, &f, a.margin)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    }
    let clearance = match (&r.min_clearance, r.guaranteed_clearance_m) {
        (Some(c), Some(g)) => format!(
            "least clearance {:.1} mm at points[{}] ({} to the {}), at least {:.1} mm along the whole motion",
            c.distance_m * 1e3,
            c.index,
            c.link,
            c.obstacle,
            g.max(0.0) * 1e3
        ),
        _ => "no obstacle to measure against".to_string(),
    };
    if r.problems.is_empty() {
        if !a.json {
            println!(
                "{}: valid (URDF limits, velocities, accelerations; {clearance}; margin {:.1} mm; {} distance queries)",
                plan.display(),
                a.margin * 1e3,
                r.queries
            );
        }
        return Ok(());
    }
    for p in &r.problems {
        eprintln!("  {p}");
    }
    anyhow::bail!(
        "{}: {} problems ({clearance})",
        plan.display(),
        r.problems.len()
    )
}

fn run_feasible(a: FeasibleArgs, quiet: bool) -> Result<()> {
    let params = a.params.params()?;
    a.viz.check()?;
    let shape = a.shape.params();
    primgrasp::robotcmd::run_feasible(
        &a.input.cloud,
        a.input.intrinsics.as_deref(),
        a.input.depth_scale,
        a.input.pick(),
        a.input.camera_pose.as_deref(),
        &params,
        &shape,
        a.shape.robot.as_deref(),
        a.json,
        primgrasp::robotcmd::FeasibleOptions {
            budget_ms: a.budget_ms,
            pregrasp: a.pregrasp,
            seed: a.ik_seed,
        },
        &a.viz,
        quiet,
    )
}

fn run_eval(what: EvalCmd, quiet: bool) -> Result<()> {
    match what {
        EvalCmd::Segment {
            inputs,
            subset,
            params,
            json,
            against,
        } => {
            use primgrasp::evalsegment as es;
            let params = params.params()?;
            let files = es::cloud_files(&inputs)?;
            let scenes = es::run(&files, subset.as_deref(), &params)?;
            let other = match &against {
                Some(p) => Some(es::run_external(&files, subset.as_deref(), p)?),
                None => None,
            };
            if json {
                let mut j =
                    serde_json::json!({ "summary": es::summarise(&scenes), "scenes": scenes });
                if let (Some(p), Some(o)) = (&against, &other) {
                    j["against"] = serde_json::json!({
                        "program": p.display().to_string(),
                        "summary": es::summarise(o),
                        "scenes": o,
                    });
                }
                println!("{}", serde_json::to_string(&j)?);
            } else {
                print!("{}", es::table(&scenes));
                if let (Some(p), Some(o)) = (&against, &other) {
                    let name = p.file_name().map_or_else(
                        || p.display().to_string(),
                        |n| n.to_string_lossy().into_owned(),
                    );
                    println!("\n{name} on the same clouds:");
                    print!("{}", es::table(o));
                    println!("\nside by side:");
                    print!("{}", es::side_by_side(&scenes, o, &name));
                }
            }
            Ok(())
        }
        EvalCmd::Soak {
            scenes,
            seed,
            margin,
            clearance,
            json,
            simulate,
            friction,
            save_misses,
        } => {
            anyhow::ensure!(scenes >= 1, "--scenes must be at least 1");
            anyhow::ensure!(
                margin.is_finite() && (0.0..1.0).contains(&margin),
                "--margin {margin}: need a safety margin in metres in [0, 1)"
            );
            anyhow::ensure!(
                clearance.is_finite() && (0.0..=0.1).contains(&clearance),
                "--clearance {clearance}: need a distance in metres in [0, 0.1]"
            );
            let robot = primgrasp::robotcmd::load_robot(None)?;
            primgrasp_ompl_sys::load()?;
            primgrasp_ompl_sys::set_log_level(primgrasp_ompl_sys::log::ERROR);
            let bar = std::sync::Mutex::new(primgrasp::progress::Progress::new(
                "eval soak",
                "scenes",
                scenes as u64,
                quiet,
            ));
            let mesh_dir = PathBuf::from("../shared/data/meshes");
            let params = primgrasp::soak::SoakParams {
                scenes,
                seed,
                margin_m: margin,
                clearance_m: clearance,
                simulate: if simulate {
                    let gripper = primgrasp::pipeline::load_gripper(None)?;
                    let sim = primgrasp_sim::SimParams {
                        friction,
                        finger_torque_nm: gripper.finger_torque,
                        finger_speed_rad_s: gripper.finger_speed,
                        frame_every_s: 0.0,
                        ..Default::default()
                    };
                    sim.check().map_err(|e| anyhow::anyhow!("{e}"))?;
                    Some(sim)
                } else {
                    None
                },
                save_misses,
            };
            let out = primgrasp::soak::run(&robot, &params, &mesh_dir, || {
                bar.lock().unwrap_or_else(|e| e.into_inner()).inc();
            })?;
            bar.into_inner().unwrap_or_else(|e| e.into_inner()).finish();
            if json {
                println!("{}", serde_json::to_string_pretty(&out)?);
            } else {
                print!("{}", primgrasp::soak::table(&out));
            }
            let invalid = out
                .iter()
                .filter(|s| matches!(s.outcome, primgrasp::soak::SoakOutcome::Invalid { .. }))
                .count();
            anyhow::ensure!(
                invalid == 0,
                "eval soak: {invalid} invalid plans (listed above)"
            );
            Ok(())
        }
        EvalCmd::Intent { trials, seed } => {
            anyhow::ensure!(trials >= 1, "--trials must be at least 1");
            primgrasp::intentcmd::eval_intent(trials, seed, quiet)
        }
        EvalCmd::Grasps {
            runs,
            seed,
            friction,
            mass_scale,
            contact,
            grasp_depth,
            close_time,
            rank,
            no_ground_truth,
            only,
            save_misses,
            json,
        } => {
            use primgrasp::evalgrasps::{self, GraspMode};
            anyhow::ensure!(runs >= 1, "--runs must be at least 1");
            if let Some(t) = close_time {
                anyhow::ensure!(
                    t.is_finite() && (0.0..=30.0).contains(&t),
                    "--close-time {t}: need seconds in [0, 30]"
                );
            }
            let mut entries = primgrasp::eval::catalogue();
            let mesh_dir = PathBuf::from("../shared/data/meshes");
            let meshes = primgrasp::eval::mesh_catalogue(&mesh_dir);
            if meshes.is_empty() {
                eprintln!("note: ../shared/data/meshes not found; the YCB meshes are left out");
            }
            entries.extend(meshes);
            if let Some(o) = &only {
                anyhow::ensure!(
                    entries.iter().any(|e| e.name.contains(o.as_str())),
                    "--only {o:?}: no catalogue entry matches"
                );
            }
            let robot = primgrasp::robotcmd::load_robot(None)?;
            let mut gripper = primgrasp::pipeline::load_gripper(None)?;
            gripper.depth_rule = grasp_depth.rule();
            let hulls =
                primgrasp_sim::LinkHulls::load(&robot).map_err(|e| anyhow::anyhow!("{e}"))?;
            let mut sim = primgrasp_sim::SimParams {
                friction,
                mass_scale,
                finger_torque_nm: gripper.finger_torque,
                finger_speed_rad_s: gripper.finger_speed,
                frame_every_s: 0.0,
                ..Default::default()
            };
            contact.apply(&mut sim)?;
            seed_ompl(seed)?;
            let p = evalgrasps::GraspEvalParams {
                runs,
                seed,
                sim,
                gripper,
                close_time,
                design_friction: rank.design_friction(),
                ground_truth: !no_ground_truth,
                save_misses: save_misses.as_deref(),
                only: only.as_deref(),
            };
            let t = Instant::now();
            let mut bar: Option<primgrasp::progress::Progress> = None;
            let views =
                evalgrasps::run_grasps(&entries, &robot, &hulls, &p, &mesh_dir, |done, total| {
                    bar.get_or_insert_with(|| {
                        primgrasp::progress::Progress::new(
                            "eval grasps",
                            "views",
                            total as u64,
                            quiet,
                        )
                    })
                    .set(done as u64);
                })?;
            if let Some(b) = bar {
                b.finish();
            }
            if json {
                println!("{}", serde_json::to_string(&views)?);
                return Ok(());
            }
            let modes: &[GraspMode] = if no_ground_truth {
                &[GraspMode::Detected]
            } else {
                &[GraspMode::Detected, GraspMode::GroundTruth]
            };
            for &m in modes {
                let (table, rate) = evalgrasps::table(&entries, &views, m);
                println!(
                    "{}:",
                    match m {
                        GraspMode::Detected => "detected grasps (the whole pipeline)",
                        GraspMode::GroundTruth =>
                            "ground-truth primitive's grasps (perception left out)",
                    }
                );
                println!("{table}");
                println!("not held:\n{}", evalgrasps::misses(&views, m));
                println!("held: {rate:.1} % of the planned views");
            }
            println!(
                "μ = {friction}, masses × {mass_scale}, grasp depth {}, close time {}, rank by {}; {} views in {:.0} s (seed {seed}, {runs} runs per pose)",
                gripper.depth_rule.name(),
                close_time.map_or("from robot.toml".to_string(), |t| format!("{t} s")),
                match rank { Rank::Robustness => "robustness (μ ≤ 0.3 first), then distance", Rank::Distance => "joint distance" },
                views.len(),
                t.elapsed().as_secs_f64()
            );
            Ok(())
        }
        EvalCmd::Primitives { runs, seed, shape } => {
            anyhow::ensure!(runs >= 1, "--runs must be at least 1");
            let mut entries = primgrasp::eval::catalogue();
            let mesh_dir = PathBuf::from("../shared/data/meshes");
            let meshes = primgrasp::eval::mesh_catalogue(&mesh_dir);
            if meshes.is_empty() {
                eprintln!("note: ../shared/data/meshes not found; the YCB meshes are left out");
            }
            entries.extend(meshes);
            let params = shape.params();
            let mut bar: Option<primgrasp::progress::Progress> = None;
            let trials = primgrasp::eval::run_primitives(
                &entries,
                runs,
                seed,
                &params,
                &mesh_dir,
                |done, total| {
                    bar.get_or_insert_with(|| {
                        primgrasp::progress::Progress::new(
                            "eval primitives",
                            "views",
                            total as u64,
                            quiet,
                        )
                    })
                    .set(done as u64);
                },
            );
            if let Some(b) = bar {
                b.finish();
            }
            let (table, acc) = primgrasp::eval::table_v(&entries, &trials);
            println!("{table}");
            println!("grasp positions against the analytic grasps of the ground-truth primitive (correctly classified views, grasps matched by label):");
            println!(
                "{}",
                primgrasp::eval::grasp_error_summary(&entries, &trials)
            );
            println!("overall accuracy: {acc:.1} % over {} views ({runs} runs per pose configuration, seed {seed})", trials.len());
            Ok(())
        }
    }
}

fn print_scene(name: &str, s: &primgrasp_segment::TableScene, load_ms: f64) {
    let f = if s.frame_estimated {
        "estimated table frame (z up, x along the view)"
    } else {
        "base frame"
    };
    let p = &s.plane;
    let c = &s.plane_camera;
    println!("{name}: {} objects, in the {f}", s.objects.len());
    println!(
        "support plane: normal ({:.4}, {:.4}, {:.4}) offset {:.4} m, {} inliers; camera frame: normal ({:.4}, {:.4}, {:.4}) offset {:.4} m",
        p.normal.x, p.normal.y, p.normal.z, p.d, s.plane_inliers.len(), c.normal.x, c.normal.y, c.normal.z, c.d
    );
    let cam = pose_to_xyz_xyzw(&s.base_from_camera);
    println!(
        "camera pose: {:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5}",
        cam[0], cam[1], cam[2], cam[3], cam[4], cam[5], cam[6]
    );
    for o in &s.objects {
        let b = &o.bounds;
        println!(
            "  object {}: {:6} points, centroid ({:.3}, {:.3}, {:.3}) m, upright box {:.3} × {:.3} × {:.3} m",
            o.id,
            o.indices.len(),
            o.centroid.x,
            o.centroid.y,
            o.centroid.z,
            2.0 * b.half_extents.x,
            2.0 * b.half_extents.y,
            2.0 * b.half_extents.z
        );
    }
    let t = &s.timings;
    println!(
        "time: load {load_ms:.1} ms, segmentation {:.1} ms (plane {:.1}, prism {:.1}, clusters {:.1}, outliers+MLS {:.1})",
        t.total, t.plane, t.prism, t.clustering, t.filtering
    );
}

fn run_synth(a: SynthArgs) -> Result<()> {
    let spec = match (&a.scene, &a.builtin) {
        (Some(p), _) => SceneSpec::read(p)?,
        (None, Some(b)) => SceneSpec::builtin(b)?,
        (None, None) => SceneSpec::builtin("default")?,
    };
    let scan = render(&spec, a.seed)?;
    let fmt = match a.format {
        Encoding::Ascii => DataFormat::Ascii,
        Encoding::Binary => DataFormat::Binary,
        Encoding::BinaryCompressed => DataFormat::BinaryCompressed,
    };
    write_pcd(&a.out, &scan.cloud, fmt)?;
    if let Some(t) = &a.truth {
        primgrasp_cloud::io::write_atomic(
            t,
            serde_json::to_string_pretty(&scan.truth)?.as_bytes(),
        )?;
    }
    let c = scan.truth.base_from_camera;
    println!(
        "wrote {} ({}×{}, {} finite points, {} objects)",
        a.out.display(),
        scan.cloud.width,
        scan.cloud.height,
        scan.cloud.finite_count(),
        scan.truth.objects.len()
    );
    println!(
        "camera pose: --camera-pose {},{},{},{},{},{},{}",
        c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    );
    Ok(())
}

fn run_demo(builtin: &str, seed: u64) -> Result<()> {
    let spec = SceneSpec::builtin(builtin)?;
    let t = Instant::now();
    let scan = render(&spec, seed)?;
    println!(
        "rendered built-in scene {builtin:?} (seed {seed}) in {:.0} ms",
        t.elapsed().as_secs_f64() * 1e3
    );
    let scene = segment(
        &scan.cloud,
        Some(&scan.base_from_camera),
        &SegmentParams::default(),
    )?;
    print_scene(&format!("builtin:{builtin}"), &scene, 0.0);
    println!("ground truth:");
    for o in &scan.truth.objects {
        let c = o.visible_centroid;
        println!(
            "  {} {}: visible centroid ({:.3}, {:.3}, {:.3}) m",
            o.primitive, o.kind, c[0], c[1], c[2]
        );
    }
    Ok(())
}

fn run_render(a: RenderArgs, quiet: bool) -> Result<()> {
    let mut viz = a.viz.clone();
    if !viz.wanted() {
        let stem = a
            .scene
            .file_stem()
            .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
        viz.viz = Some(PathBuf::from(format!("{stem}.png")));
    }
    viz.check()?;
    let text = std::fs::read_to_string(&a.scene)
        .with_context(|| format!("{}: cannot read the scene file", a.scene.display()))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| {
        let e = primgrasp::pickcmd::toml_error(&text, &e);
        anyhow::anyhow!("{}: not a TOML scene file: {e}", a.scene.display())
    })?;
    let d = if table.contains_key("cloud") {
        // A pick scene.
        let (input, _) = primgrasp::pickcmd::scene_input(&a.scene, None)?;
        seed_ompl(input.seed)?;
        let out = primgrasp::pickcmd::run_pick(&input, true)?;
        primgrasp::pickcmd::pick_drawing(&input, &out)
    } else {
        let spec = SceneSpec::read(&a.scene)?;
        let scan = render(&spec, a.seed)?;
        let gripper = primgrasp::pipeline::load_gripper(None)?;
        let (scene, det, _) = primgrasp::pipeline::detect_scan(&scan, &gripper)
            .with_context(|| a.scene.display().to_string())?;
        primgrasp::pictures::detect_drawing(
            &format!(
                "{} (synthetic, seed {}): {} objects",
                a.scene.display(),
                a.seed,
                scene.objects.len()
            ),
            &scan.cloud,
            &scene,
            &det,
            &gripper,
        )
    };
    viz.write(&d, quiet)
}
