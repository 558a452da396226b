//! `primgrasp._core`: the Rust half of the Python package (python/primgrasp is the other half).
//!
//! Every heavy call releases the GIL ([`Python::detach`]); every result is the same JSON the
//! CLI prints, built by the same library functions, so `to_dict()` equals `detect --json`,
//! `feasible --json` and plan.json. Errors are `primgrasp.Error` subclasses carrying the CLI's
//! one-sentence message: `FileError` (also an `OSError`) when a file cannot be read or written,
//! `InputError` (also a `ValueError`) for bad content or values, `PlanningError` (also a
//! `RuntimeError`) when nothing can be picked.
#![allow(unsafe_code)] // pyo3's macros expand to FFI glue.
#![deny(missing_docs)]

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use primgrasp::pickcmd::{GraspSource, PickInput};
use primgrasp_cloud::frames::Pose;
use pyo3::exceptions::{PyException, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};
use std::path::PathBuf;
use std::sync::Arc;

pyo3::create_exception!(
    primgrasp,
    Error,
    PyException,
    "Every primgrasp error: one sentence naming the file, field or value, as the CLI prints it."
);

static FILE_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static INPUT_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static PLANNING_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

fn raise(py: Python<'_>, cell: &PyOnceLock<Py<PyType>>, msg: String) -> PyErr {
    match cell.get(py) {
        Some(t) => PyErr::from_type(t.bind(py).clone(), msg),
        None => Error::new_err(msg),
    }
}

/// An anyhow error as the Python exception the CLI's sentence belongs to.
fn py_err<E: Into<anyhow::Error>>(e: E) -> PyErr {
    let e: anyhow::Error = e.into();
    let msg = primgrasp::error_sentence(&e);
    Python::attach(|py| {
        if primgrasp::is_io_error(&e) {
            raise(py, &FILE_ERROR, msg)
        } else if primgrasp::is_planner_error(&e) {
            // No grasp was tried.
            let err = raise(py, &PLANNING_ERROR, msg);
            let _ = err
                .value(py)
                .setattr("attempts", Vec::<AttemptTuple>::new());
            err
        } else {
            raise(py, &INPUT_ERROR, msg)
        }
    })
}

fn input_err(msg: String) -> PyErr {
    Python::attach(|py| raise(py, &INPUT_ERROR, msg))
}

type R<T> = PyResult<T>;

/// One grasp tried by `pick`: (object id, grasp index in the object, label, outcome).
type AttemptTuple = (usize, usize, String, String);

/// A point cloud: row-major points in metres (NaN: no return), organized (height > 1) or not.
#[pyclass(frozen, module = "primgrasp._core")]
pub struct Cloud {
    inner: Arc<primgrasp_cloud::Cloud>,
}

#[pymethods]
impl Cloud {
    /// A cloud from numpy: `xyz` is (H, W, 3) (organized) or (N, 3), float32 or float64,
    /// metres, NaN for no return; `rgb` is the same shape, uint8. float32 C-contiguous input is
    /// copied once, straight into the cloud's own layout.
    #[staticmethod]
    #[pyo3(signature = (xyz, rgb=None))]
    fn from_numpy(
        py: Python<'_>,
        xyz: &Bound<'_, PyAny>,
        rgb: Option<&Bound<'_, PyAny>>,
    ) -> R<Self> {
        let (points, width, height) = points_from_numpy(xyz)?;
        let rgba = match rgb {
            None => None,
            Some(c) => {
                let c: PyReadonlyArrayDyn<'_, u8> = c.extract().map_err(|_| {
                    input_err("rgb: expected a uint8 array of the same shape as xyz".into())
                })?;
                if c.shape() != xyz_shape(xyz)?.as_slice() {
                    return Err(input_err(format!(
                        "rgb: shape {:?} is not xyz's {:?}",
                        c.shape(),
                        xyz_shape(xyz)?
                    )));
                }
                let flat: Vec<u8> = match c.as_slice() {
                    Ok(s) => s.to_vec(),
                    Err(_) => c.as_array().iter().copied().collect(),
                };
                Some(
                    flat.chunks_exact(3)
                        .map(|p| {
                            0xFF00_0000
                                | (u32::from(p[0]) << 16)
                                | (u32::from(p[1]) << 8)
                                | u32::from(p[2])
                        })
                        .collect(),
                )
            }
        };
        let _ = py;
        Ok(Cloud {
            inner: Arc::new(primgrasp_cloud::Cloud {
                width,
                height,
                points,
                rgba,
                ..Default::default()
            }),
        })
    }

    /// The points as float32: (H, W, 3) for an organized cloud, else (N, 3) (a copy).
    #[getter]
    fn xyz<'py>(&self, py: Python<'py>) -> R<Bound<'py, PyAny>> {
        let c = &self.inner;
        let flat: Vec<f32> = c.points.iter().flatten().copied().collect();
        let a = flat.into_pyarray(py);
        let shape: Vec<usize> = if c.height > 1 {
            vec![c.height, c.width, 3]
        } else {
            vec![c.points.len(), 3]
        };
        Ok(a.reshape(shape)?.into_any())
    }

    /// The colours as uint8 RGB in `xyz`'s shape, or None.
    #[getter]
    fn rgb<'py>(&self, py: Python<'py>) -> R<Option<Bound<'py, PyAny>>> {
        let c = &self.inner;
        let Some(rgba) = &c.rgba else { return Ok(None) };
        let flat: Vec<u8> = rgba
            .iter()
            .flat_map(|v| [(v >> 16) as u8, (v >> 8) as u8, *v as u8])
            .collect();
        let shape: Vec<usize> = if c.height > 1 {
            vec![c.height, c.width, 3]
        } else {
            vec![rgba.len(), 3]
        };
        Ok(Some(flat.into_pyarray(py).reshape(shape)?.into_any()))
    }

    /// Points per row.
    #[getter]
    fn width(&self) -> usize {
        self.inner.width
    }

    /// Rows (1: unorganized).
    #[getter]
    fn height(&self) -> usize {
        self.inner.height
    }

    /// Whether the cloud keeps its sensor's rows and columns.
    #[getter]
    fn is_organized(&self) -> bool {
        self.inner.is_organized()
    }

    /// Points with finite coordinates.
    #[getter]
    fn finite_count(&self) -> usize {
        self.inner.finite_count()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Cloud({} x {}, {} finite points{})",
            self.inner.width,
            self.inner.height,
            self.inner.finite_count(),
            if self.inner.rgba.is_some() {
                ", rgb"
            } else {
                ""
            }
        )
    }
}

fn xyz_shape(xyz: &Bound<'_, PyAny>) -> R<Vec<usize>> {
    let a: &Bound<'_, numpy::PyUntypedArray> = xyz.cast().map_err(|_| {
        input_err("xyz: expected a numpy array of shape (H, W, 3) or (N, 3)".into())
    })?;
    Ok(a.shape().to_vec())
}

fn points_from_numpy(xyz: &Bound<'_, PyAny>) -> R<(Vec<[f32; 3]>, usize, usize)> {
    let shape = xyz_shape(xyz)?;
    let (width, height) = match shape.as_slice() {
        [h, w, 3] => (*w, *h),
        [n, 3] => (*n, 1),
        s => {
            return Err(input_err(format!(
                "xyz: shape {s:?}: expected (H, W, 3) for an organized cloud or (N, 3)"
            )))
        }
    };
    let points: Vec<[f32; 3]> = if let Ok(a) = xyz.extract::<PyReadonlyArrayDyn<'_, f32>>() {
        match a.as_slice() {
            Ok(s) => s.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect(),
            Err(_) => {
                let v: Vec<f32> = a.as_array().iter().copied().collect();
                v.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
            }
        }
    } else if let Ok(a) = xyz.extract::<PyReadonlyArrayDyn<'_, f64>>() {
        let v: Vec<f32> = a.as_array().iter().map(|x| *x as f32).collect();
        v.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
    } else {
        return Err(input_err(
            "xyz: expected float32 or float64 values (metres, NaN for no return)".into(),
        ));
    };
    if points.iter().any(|p| p.iter().any(|v| v.is_infinite())) {
        return Err(input_err(
            "xyz: infinite coordinates: use NaN to mark a missing point".into(),
        ));
    }
    if width * height == 0 {
        return Err(input_err("xyz: the cloud has no points".into()));
    }
    Ok((points, width, height))
}

/// Reads a cloud file: .pcd (ascii, binary, binary_compressed), .ply, a ROS recording (.mcap,
/// a ROS 1 .bag, a ROS 2 .db3 or bag folder; message `message`, from 0, of the sensor_msgs/PointCloud2 topic `topic`, which may be left
/// out when there is only one), or a 16-bit depth .png with `intrinsics` ("fx,fy,cx,cy") and
/// `depth_scale` (metres per unit).
#[pyfunction]
#[pyo3(signature = (path, intrinsics=None, depth_scale=0.001, topic=None, message=0))]
fn load_cloud(
    py: Python<'_>,
    path: PathBuf,
    intrinsics: Option<String>,
    depth_scale: f64,
    topic: Option<String>,
    message: usize,
) -> R<Cloud> {
    let c = py
        .detach(|| {
            let pick = primgrasp::input::Pick {
                topic: topic.as_deref(),
                index: message,
            };
            primgrasp::input::load_cloud(&path, intrinsics.as_deref(), depth_scale, pick)
        })
        .map_err(py_err)?;
    Ok(Cloud { inner: Arc::new(c) })
}

/// The camera's pose from a recording's /tf_static and /tf: `frame` (None: the robot's base
/// link, `root` for the MICO) ← the frame of the PointCloud2 message that `load_cloud` would
/// read (`topic`, `message`), at its stamp; [x, y, z, qx, qy, qz, qw] (m; quaternion x y z w).
#[pyfunction]
#[pyo3(signature = (path, frame=None, topic=None, message=0))]
fn camera_pose_from_tf(
    py: Python<'_>,
    path: PathBuf,
    frame: Option<String>,
    topic: Option<String>,
    message: usize,
) -> R<[f64; 7]> {
    let pose = py
        .detach(|| {
            let pick = primgrasp::input::Pick {
                topic: topic.as_deref(),
                index: message,
            };
            let arg = match &frame {
                Some(f) => format!("tf:{f}"),
                None => "tf".to_string(),
            };
            primgrasp::input::load_cloud_and_pose(&path, None, 0.001, pick, Some(&arg), None)
                .map(|(_, p)| p)
        })
        .and_then(|p| p.ok_or_else(|| anyhow::anyhow!("{}: no camera pose", path.display())))
        .map_err(py_err)?;
    Ok(primgrasp_cloud::frames::pose_to_xyz_xyzw(&pose))
}

/// A robot: its URDF, joint limits, named configurations and gripper.
#[pyclass(frozen, module = "primgrasp._core")]
pub struct Robot {
    inner: Arc<primgrasp_robot::Robot>,
    gripper: primgrasp_grasp::Gripper,
}

#[pymethods]
impl Robot {
    /// The robot in folder `path` (robot.toml + URDF); None: ./robots/mico when it exists,
    /// else the built-in Kinova MICO.
    #[staticmethod]
    #[pyo3(signature = (path=None))]
    fn load(py: Python<'_>, path: Option<PathBuf>) -> R<Self> {
        let (r, g) = py
            .detach(|| -> anyhow::Result<_> {
                let r = primgrasp::robotcmd::load_robot(path.as_deref())?;
                let g = primgrasp::pipeline::load_gripper(path.as_deref())?;
                Ok((r, g))
            })
            .map_err(py_err)?;
        Ok(Robot {
            inner: Arc::new(r),
            gripper: g,
        })
    }

    /// The planning joints, in the order of every configuration.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names.clone()
    }

    /// The URDF's velocity limits, rad/s.
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.velocity_limits.clone().into_pyarray(py)
    }

    /// A named configuration (Home, Retract, …), rad.
    fn named<'py>(&self, py: Python<'py>, name: &str) -> R<Bound<'py, PyArray1<f64>>> {
        Ok(self.inner.named(name).map_err(py_err)?.into_pyarray(py))
    }

    /// The tool pose (4×4, base frame) at configuration `q`.
    fn fk<'py>(&self, py: Python<'py>, q: Vec<f64>) -> R<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.joint_names.len();
        if q.len() != n || q.iter().any(|v| !v.is_finite()) {
            return Err(input_err(format!(
                "q: need {n} finite joint values ({}), got {}",
                self.inner.joint_names.join(", "),
                q.len()
            )));
        }
        Ok(matrix(py, &self.inner.arm.fk(&q)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot({}, joints {})",
            self.inner.tip_link(),
            self.inner.joint_names.join(", ")
        )
    }
}

fn matrix<'py>(py: Python<'py>, p: &nalgebra::Isometry3<f64>) -> Bound<'py, PyArray2<f64>> {
    let m = p.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|r| (0..4).map(|c| m[(r, c)]).collect())
        .collect();
    #[allow(clippy::expect_used)]
    PyArray2::from_vec2(py, &rows).expect("4 rows of 4")
}

/// The default robot, loaded once per process (./robots/mico as the working directory was then,
/// else the built-in MICO).
static DEFAULT_ROBOT: std::sync::OnceLock<(Arc<primgrasp_robot::Robot>, primgrasp_grasp::Gripper)> =
    std::sync::OnceLock::new();

fn robot_or_default(
    py: Python<'_>,
    robot: Option<&Robot>,
) -> R<(Arc<primgrasp_robot::Robot>, primgrasp_grasp::Gripper)> {
    if let Some(r) = robot {
        return Ok((r.inner.clone(), r.gripper));
    }
    if let Some(d) = DEFAULT_ROBOT.get() {
        return Ok(d.clone());
    }
    let r = Robot::load(py, None)?;
    Ok(DEFAULT_ROBOT.get_or_init(|| (r.inner, r.gripper)).clone())
}

/// base_from_camera as [x, y, z, qx, qy, qz, qw] or a 4×4 matrix.
fn camera(arg: Option<&Bound<'_, PyAny>>) -> R<Option<Pose>> {
    let Some(a) = arg else { return Ok(None) };
    if a.is_none() {
        return Ok(None);
    }
    let v: Vec<f64> = if let Ok(m) = a.extract::<PyReadonlyArrayDyn<'_, f64>>() {
        if m.shape() == [4, 4] {
            let s = m.as_array();
            let r = nalgebra::Matrix3::from_fn(|i, j| s[[i, j]]);
            let rot = nalgebra::Rotation3::from_matrix(&r);
            let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
            vec![s[[0, 3]], s[[1, 3]], s[[2, 3]], q.i, q.j, q.k, q.w]
        } else {
            m.as_array().iter().copied().collect()
        }
    } else {
        a.extract().map_err(|_| {
            input_err("base_from_camera: expected [x, y, z, qx, qy, qz, qw] or a 4x4 matrix".into())
        })?
    };
    if v.len() != 7 {
        return Err(input_err(format!(
            "base_from_camera: {} values: expected [x, y, z, qx, qy, qz, qw] or a 4x4 matrix",
            v.len()
        )));
    }
    let (p, _) = primgrasp_cloud::frames::pose_from_xyz_xyzw(
        "base_from_camera",
        [v[0], v[1], v[2]],
        [v[3], v[4], v[5], v[6]],
    )
    .map_err(py_err)?;
    Ok(Some(p))
}

/// A detected scene: the support plane, the objects, their primitives and grasps.
#[pyclass(frozen, module = "primgrasp._core")]
pub struct Scene {
    cloud: Arc<primgrasp_cloud::Cloud>,
    scene: primgrasp_segment::TableScene,
    det: Vec<primgrasp::report::Detection>,
    detect_ms: f64,
    json: String,
}

#[pymethods]
impl Scene {
    /// `detect --json` of this scene, as a string.
    #[getter]
    fn json(&self) -> String {
        self.json.clone()
    }

    /// Detection time (segmentation, shape analysis and grasps), ms.
    #[getter]
    fn detect_ms(&self) -> f64 {
        self.detect_ms
    }
}

/// Segments the cloud (support plane, clusters) and analyses every object (primitive fit,
/// grasps), as `primgrasp detect`.
#[pyfunction]
#[pyo3(signature = (cloud, base_from_camera=None, robot=None))]
fn detect(
    py: Python<'_>,
    cloud: &Cloud,
    base_from_camera: Option<&Bound<'_, PyAny>>,
    robot: Option<&Robot>,
) -> R<Scene> {
    let pose = camera(base_from_camera)?;
    let (_, gripper) = robot_or_default(py, robot)?;
    let c = cloud.inner.clone();
    let out = py.detach(|| -> anyhow::Result<_> {
        let (scene, det, detect_ms) = primgrasp::pipeline::detect(
            &c,
            pose.as_ref(),
            &primgrasp_segment::SegmentParams::default(),
            &primgrasp_shape::classify::ShapeParams::default(),
            &gripper,
        )?;
        let json = serde_json::to_string(&primgrasp::pipeline::detect_json(
            &scene, &det, false, 0.0, detect_ms,
        ))?;
        Ok((scene, det, detect_ms, json))
    });
    let (scene, det, detect_ms, json) = out.map_err(py_err)?;
    Ok(Scene {
        cloud: c,
        scene,
        det,
        detect_ms,
        json,
    })
}

/// Every grasp's feasibility on `robot` (IK within `budget_ms`, collision at the grasp and the
/// pre-grasp `pregrasp` m back), as `primgrasp feasible --json`: returns that JSON.
#[pyfunction]
#[pyo3(signature = (scene, robot=None, seed=0, budget_ms=50.0, pregrasp=0.1))]
fn feasible(
    py: Python<'_>,
    scene: &Scene,
    robot: Option<&Robot>,
    seed: u64,
    budget_ms: f64,
    pregrasp: f64,
) -> R<String> {
    let (robot, gripper) = robot_or_default(py, robot)?;
    let opts = primgrasp::robotcmd::FeasibleOptions {
        budget_ms,
        pregrasp,
        seed,
    };
    py.detach(|| -> anyhow::Result<String> {
        opts.check()?;
        let (verdicts, _, ms) = primgrasp::robotcmd::feasibility(
            &scene.cloud,
            &scene.scene,
            &scene.det,
            &robot,
            gripper,
            &opts,
            "the cloud",
        )?;
        let j = primgrasp::robotcmd::feasible_json(
            &scene.scene,
            &scene.det,
            &verdicts,
            &robot,
            0.0,
            scene.detect_ms,
            ms,
        );
        Ok(serde_json::to_string(&j)?)
    })
    .map_err(py_err)
}

fn start_config(robot: &primgrasp_robot::Robot, start: Option<&Bound<'_, PyAny>>) -> R<Vec<f64>> {
    use primgrasp::pickcmd::{resolve_start, Start};
    let s = match start {
        None => None,
        Some(s) if s.is_none() => None,
        Some(s) => Some(if let Ok(name) = s.extract::<String>() {
            Start::Named(name)
        } else {
            let q: Vec<f64> = s.extract().map_err(|_| {
                input_err("start: expected a configuration name or joint values (rad)".into())
            })?;
            Start::Values(q)
        }),
    };
    resolve_start(robot, s.as_ref(), "start").map_err(py_err)
}

fn pick_input(
    py: Python<'_>,
    cloud: &Cloud,
    base_from_camera: Option<&Bound<'_, PyAny>>,
    robot: Option<&Robot>,
    start: Option<&Bound<'_, PyAny>>,
    seed: u64,
) -> R<PickInput> {
    let camera = camera(base_from_camera)?.ok_or_else(|| {
        input_err(
            "base_from_camera: pick needs the camera pose in the robot's base frame \
             ([x, y, z, qx, qy, qz, qw] or 4x4)"
                .into(),
        )
    })?;
    let (robot, gripper) = robot_or_default(py, robot)?;
    let start = start_config(&robot, start)?;
    Ok(PickInput {
        cloud: (*cloud.inner).clone(),
        camera,
        robot: (*robot).clone(),
        gripper,
        start,
        target: None,
        params: Default::default(),
        seed,
        name: "the cloud".into(),
        grasp_source: GraspSource::Detected,
        clearance: primgrasp_plan::DEFAULT_CLEARANCE_M,
    })
}

/// Plans a pick: detect, feasibility, RRT-Connect to the pre-grasp, approach, close, lift, QP
/// smoothing, timing. Returns plan.json's text; raises PlanningError (with every grasp's
/// outcome) when nothing can be picked.
#[pyfunction]
#[pyo3(signature = (cloud, base_from_camera, robot=None, start=None, seed=0, velocity_scale=1.0, target=None))]
#[allow(clippy::too_many_arguments)]
fn pick(
    py: Python<'_>,
    cloud: &Cloud,
    base_from_camera: Option<&Bound<'_, PyAny>>,
    robot: Option<&Robot>,
    start: Option<&Bound<'_, PyAny>>,
    seed: u64,
    velocity_scale: f64,
    target: Option<[f64; 2]>,
) -> R<(String, Vec<AttemptTuple>)> {
    let mut input = pick_input(py, cloud, base_from_camera, robot, start, seed)?;
    if !(velocity_scale > 0.0 && velocity_scale <= 1.0) {
        return Err(input_err(format!(
            "velocity_scale = {velocity_scale}: need a factor in (0, 1] of the robot's velocity limits"
        )));
    }
    input.params.velocity_scale = velocity_scale;
    input.target = target;
    let out = py
        .detach(|| primgrasp::pickcmd::run_pick(&input, true))
        .map_err(py_err)?;
    let attempts: Vec<AttemptTuple> = out
        .attempts
        .iter()
        .map(|a| {
            (
                a.object_id,
                a.grasp_index,
                a.label.to_string(),
                a.outcome.to_string(),
            )
        })
        .collect();
    match &out.plan {
        Some(plan) => {
            let j = primgrasp::pickcmd::plan_json(&input.robot, plan, false);
            let text = serde_json::to_string(&j).map_err(py_err)?;
            Ok((text, attempts))
        }
        None => {
            let msg = format!(
                "{}: nothing can be picked ({} grasps of {} objects tried)",
                input.name,
                out.attempts.len(),
                out.objects.len()
            );
            let err = raise(py, &PLANNING_ERROR, msg);
            let _ = err.value(py).setattr("attempts", attempts);
            Err(err)
        }
    }
}

/// Checks a plan (plan.json's text) against the world detected in `cloud` with the independent
/// validator (`primgrasp validate`): joint names, URDF limits, velocity and acceleration limits,
/// and clearance >= `margin_m` along the whole motion. Returns `validate --json`'s report, as
/// JSON text.
#[pyfunction]
#[pyo3(signature = (plan_json, cloud, base_from_camera, robot=None, seed=0, margin_m=0.005))]
fn validate(
    py: Python<'_>,
    plan_json: &str,
    cloud: &Cloud,
    base_from_camera: Option<&Bound<'_, PyAny>>,
    robot: Option<&Robot>,
    seed: u64,
    margin_m: f64,
) -> R<String> {
    if !(margin_m.is_finite() && (0.0..1.0).contains(&margin_m)) {
        return Err(input_err(format!(
            "margin_m = {margin_m}: need a safety margin in metres in [0, 1)"
        )));
    }
    let input = pick_input(py, cloud, base_from_camera, robot, None, seed)?;
    py.detach(|| -> anyhow::Result<String> {
        let f =
            primgrasp::pickcmd::parse_plan(plan_json, std::path::Path::new("plan"), &input.robot)?;
        let r = primgrasp::validate::validate_file(&input, &f, margin_m)?;
        Ok(serde_json::to_string(&r)?)
    })
    .map_err(py_err)
}

/// Shared-control intent: which grasp the operator is heading for, from the tool's poses.
#[pyclass(module = "primgrasp._core")]
pub struct IntentTracker {
    inner: primgrasp_grasp::intent::IntentTracker,
    names: Vec<String>,
}

#[pymethods]
impl IntentTracker {
    /// A tracker over every grasp of `scene_json` (`detect --json`); mode "bayes" (default) or
    /// "paper" (the paper's eq. 6 confidence).
    #[new]
    #[pyo3(signature = (scene_json, mode="bayes"))]
    fn new(scene_json: &str, mode: &str) -> R<Self> {
        let mode = match mode {
            "bayes" => primgrasp_grasp::intent::Mode::Bayes,
            "paper" => primgrasp_grasp::intent::Mode::Paper,
            m => {
                return Err(input_err(format!(
                    "mode = {m:?}: expected \"bayes\" or \"paper\""
                )))
            }
        };
        let c = primgrasp::intentcmd::parse_grasps(scene_json, std::path::Path::new("scene"))
            .map_err(py_err)?;
        let names = c.iter().map(|c| c.name.clone()).collect();
        let params = primgrasp_grasp::intent::IntentParams {
            mode,
            ..Default::default()
        };
        let inner = primgrasp_grasp::intent::IntentTracker::new(
            c.into_iter().map(|c| c.candidate).collect(),
            params,
        )
        .map_err(|e| input_err(e.to_string()))?;
        Ok(IntentTracker { inner, names })
    }

    /// Feeds the tool pose at time `t` (s): [x, y, z, qx, qy, qz, qw]. Returns the confidence
    /// of every grasp, in the scene's order.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        pose: [f64; 7],
    ) -> R<Bound<'py, PyArray1<f64>>> {
        let (p, _) = primgrasp_cloud::frames::pose_from_xyz_xyzw(
            "tool_pose",
            [pose[0], pose[1], pose[2]],
            [pose[3], pose[4], pose[5], pose[6]],
        )
        .map_err(py_err)?;
        self.inner
            .update(t, &p)
            .map_err(|e| input_err(e.to_string()))?;
        Ok(self.inner.confidence().to_vec().into_pyarray(py))
    }

    /// The grasps' names (`object N primitive label`).
    #[getter]
    fn names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// The index of the most likely grasp.
    #[getter]
    fn best(&self) -> usize {
        self.inner.best()
    }
}

/// Writes `text` to `path` atomically (a temporary file, then a rename): no partial file.
#[pyfunction]
fn write_atomic(py: Python<'_>, path: PathBuf, text: &str) -> R<()> {
    py.detach(|| primgrasp_cloud::io::write_atomic(&path, text.as_bytes()))
        .map_err(py_err)
}

fn subclass(
    py: Python<'_>,
    m: &Bound<'_, PyModule>,
    name: &str,
    bases: Bound<'_, PyTuple>,
    doc: &str,
    cell: &PyOnceLock<Py<PyType>>,
) -> R<()> {
    let d = PyDict::new(py);
    d.set_item("__doc__", doc)?;
    d.set_item("__module__", "primgrasp")?;
    let t = py
        .import("builtins")?
        .getattr("type")?
        .call1((name, bases, d))?;
    let t: Bound<'_, PyType> = t.cast_into()?;
    m.add(name, t.clone())?;
    let _ = cell.set(py, t.unbind());
    Ok(())
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let base = py.get_type::<Error>();
    m.add("Error", base.clone())?;
    subclass(
        py,
        m,
        "FileError",
        PyTuple::new(
            py,
            [
                base.clone().into_any(),
                py.get_type::<PyOSError>().into_any(),
            ],
        )?,
        "A file that cannot be read or written (also an OSError).",
        &FILE_ERROR,
    )?;
    subclass(
        py,
        m,
        "InputError",
        PyTuple::new(py, [base.clone().into_any(), py.get_type::<PyValueError>().into_any()])?,
        "Bad content or values: a malformed file, NaNs, an empty cloud, no table (also a ValueError).",
        &INPUT_ERROR,
    )?;
    subclass(
        py,
        m,
        "PlanningError",
        PyTuple::new(py, [base.into_any(), py.get_type::<PyRuntimeError>().into_any()])?,
        "Nothing can be picked; .attempts holds (object_id, grasp_index, label, outcome) per grasp (also a RuntimeError).",
        &PLANNING_ERROR,
    )?;
    m.add_class::<Cloud>()?;
    m.add_class::<Robot>()?;
    m.add_class::<Scene>()?;
    m.add_class::<IntentTracker>()?;
    m.add_function(wrap_pyfunction!(load_cloud, m)?)?;
    m.add_function(wrap_pyfunction!(camera_pose_from_tf, m)?)?;
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(feasible, m)?)?;
    m.add_function(wrap_pyfunction!(pick, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(write_atomic, m)?)?;
    Ok(())
}
