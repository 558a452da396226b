"""primgrasp: from one depth point cloud of a table scene to grasps and a collision-free,
smoothed pick trajectory for a Kinova MICO arm (Jain & Argall, ICRA 2016, and beyond).

    import primgrasp as pg
    cloud = pg.load_cloud("scan.pcd")                  # or pg.Cloud.from_numpy(xyz, rgb=None)
    robot = pg.Robot.load()                            # the built-in MICO, or pg.Robot.load("robots/mico")
    scene = pg.detect(cloud, base_from_camera=[x, y, z, qx, qy, qz, qw])
    scene.objects[0].primitive, scene.objects[0].grasps[0].pose       # pose: 4x4 numpy
    verdicts = pg.feasible(scene, robot)
    plan = pg.pick(cloud, base_from_camera, robot=robot, start="Home", seed=1)
    plan.positions, plan.times, plan.grasp_index                      # T x 6, T, int
    report = pg.validate(plan, cloud, base_from_camera, robot=robot)

Frames and units are ROS's (REP-103): metres, radians, quaternions x y z w, poses in the
robot's base frame. Every result has ``to_dict()``, equal to the CLI's JSON for the same input
(``detect --json``, ``feasible --json``, plan.json). Heavy calls release the GIL. Every error is
a :class:`Error` carrying the CLI's one-sentence message: :class:`FileError` (an ``OSError``),
:class:`InputError` (a ``ValueError``) or :class:`PlanningError` (a ``RuntimeError``).
"""

from __future__ import annotations

import os

import json as _json
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from ._core import Cloud, Error, FileError, InputError, PlanningError, Robot

__all__ = [
    "Cloud",
    "Robot",
    "Scene",
    "DetectedObject",
    "Grasp",
    "Feasibility",
    "Verdict",
    "Plan",
    "ValidationReport",
    "IntentTracker",
    "Error",
    "FileError",
    "InputError",
    "PlanningError",
    "load_cloud",
    "camera_pose_from_tf",
    "detect",
    "feasible",
    "pick",
    "validate",
]

__version__ = "0.1.0"

PoseLike = Union[Sequence[float], np.ndarray]


def load_cloud(
    path: str,
    intrinsics: Optional[str] = None,
    depth_scale: float = 0.001,
    topic: Optional[str] = None,
    message: int = 0,
) -> Cloud:
    """Reads a cloud file: .pcd (ascii, binary, binary_compressed), .ply, a ROS recording
    (.mcap, a ROS 1 .bag, a ROS 2 .db3 (or .db3.zstd) or bag folder: message ``message``, counting from 0, of the sensor_msgs/PointCloud2 topic
    ``topic``, which may be left out when the recording has only one), or a 16-bit depth .png
    with ``intrinsics`` ("fx,fy,cx,cy") and ``depth_scale`` (metres per unit).

    Raises FileError when the file cannot be read, InputError when it is malformed or empty,
    or has no such topic or message.
    """
    return _core.load_cloud(str(path), intrinsics, depth_scale, topic, message)


def camera_pose_from_tf(
    path: Union[str, "os.PathLike[str]"],
    frame: Optional[str] = None,
    topic: Optional[str] = None,
    message: int = 0,
) -> List[float]:
    """The camera's pose from a recording's /tf_static and /tf (.mcap or ROS 1 .bag):
    ``frame`` (default: the robot's base link, ``root`` for the MICO) ← the frame of the
    PointCloud2 message ``load_cloud(path, topic=topic, message=message)`` reads, at its stamp,
    as [x, y, z, qx, qy, qz, qw] (m; quaternion x y z w): the ``base_from_camera`` of
    ``detect`` and ``plan_pick``. A /tf edge is interpolated between its samples either side of the stamp, as tf2 does.

    Raises InputError when the file is not a recording or no chain joins the two frames (the
    message names the frames it has).
    """
    return list(_core.camera_pose_from_tf(str(path), frame, topic, message))


def _arr(v: Any) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)


@dataclass(frozen=True)
class Grasp:
    """One grasp of a detected object, in the base frame (``detect --json``'s grasp)."""

    kind: str
    """top, side or pinch."""
    label: str
    """The grasp's label (top, side, top-lateral, pinch-rim, side-opposite-handle, ...)."""
    object_id: int
    pose: np.ndarray
    """The tool pose, 4x4."""
    position: np.ndarray
    orientation_xyzw: np.ndarray
    width: float
    """What the fingers close on, m."""
    mu_required: Optional[float]
    """The friction coefficient the grasp needs to hold against gravity (None: cannot hold)."""
    raw: Dict[str, Any] = field(repr=False)

    @classmethod
    def _from(cls, d: Dict[str, Any]) -> "Grasp":
        return cls(
            kind=d["kind"],
            label=d["label"],
            object_id=d["object_id"],
            pose=_arr(d["pose"]),
            position=_arr(d["position"]),
            orientation_xyzw=_arr(d["orientation_xyzw"]),
            width=d["width"],
            mu_required=d.get("mu_required"),
            raw=d,
        )

    def to_dict(self) -> Dict[str, Any]:
        return _json.loads(_json.dumps(self.raw))


@dataclass(frozen=True)
class DetectedObject:
    """One object on the table: its cluster, primitive and grasps."""

    id: int
    primitive: Optional[str]
    """sphere, cylinder, box, or None when it could not be classified (see ``verdict``)."""
    centroid: np.ndarray
    num_points: int
    grasps: List[Grasp]
    fit: Optional[Dict[str, Any]]
    verdict: Optional[str]
    raw: Dict[str, Any] = field(repr=False)

    @classmethod
    def _from(cls, d: Dict[str, Any]) -> "DetectedObject":
        return cls(
            id=d["id"],
            primitive=d.get("primitive"),
            centroid=_arr(d["centroid"]),
            num_points=d["num_points"],
            grasps=[Grasp._from(g) for g in d.get("grasps") or []],
            fit=d.get("fit"),
            verdict=d.get("verdict"),
            raw=d,
        )

    def to_dict(self) -> Dict[str, Any]:
        return _json.loads(_json.dumps(self.raw))


class Scene:
    """A detected table scene (``detect``): support plane, objects, primitives, grasps."""

    def __init__(self, core: "_core.Scene"):
        self._core = core
        self._dict = _json.loads(core.json)
        self.objects: List[DetectedObject] = [DetectedObject._from(o) for o in self._dict["objects"]]
        self.support_plane: Dict[str, Any] = self._dict["support_plane"]
        self.frame: Dict[str, Any] = self._dict["frame"]

    @property
    def detect_ms(self) -> float:
        """Detection time (segmentation, shape analysis, grasps), ms."""
        return self._core.detect_ms

    def to_dict(self) -> Dict[str, Any]:
        """``primgrasp detect --json`` for the same cloud and camera pose."""
        return _json.loads(self._core.json)

    def __repr__(self) -> str:
        kinds = ", ".join(str(o.primitive) for o in self.objects)
        return f"Scene({len(self.objects)} objects: {kinds})"


def detect(cloud: Cloud, base_from_camera: Optional[PoseLike] = None, robot: Optional[Robot] = None) -> Scene:
    """Segments ``cloud`` (support plane, Euclidean clusters, MLS) and analyses every object
    (sigma/Delta, primitive fit, Top/Side/Pinch grasps), as ``primgrasp detect``.

    ``base_from_camera``: the camera pose in the robot's base frame, ``[x, y, z, qx, qy, qz, qw]``
    or 4x4; None: the frame is estimated from the table (z up, origin on it). ``robot`` gives the
    gripper (default: the built-in MICO). Releases the GIL.
    """
    return Scene(_core.detect(cloud, _pose_arg(base_from_camera), robot))


@dataclass(frozen=True)
class Verdict:
    """One grasp's feasibility (``feasible --json``'s ``feasibility``)."""

    object_id: int
    grasp_index: int
    label: str
    feasible: bool
    reason: Optional[str]
    """too_wide, out_of_reach, ik_failed, collision_at_grasp, collision_at_pregrasp."""
    detail: Optional[str]
    q: Optional[np.ndarray]
    pregrasp_q: Optional[np.ndarray]
    tool_mu_required: Optional[float] = None
    """The friction the grasp needs at the pose reached (None: rejected, or it cannot hold)."""


class Feasibility:
    """Every grasp's verdict (``feasible``)."""

    def __init__(self, text: str):
        self._text = text
        d = _json.loads(text)
        self.verdicts: List[Verdict] = []
        for o in d["objects"]:
            for k, g in enumerate(o.get("grasps") or []):
                f = g.get("feasibility") or {}
                self.verdicts.append(
                    Verdict(
                        object_id=o["id"],
                        grasp_index=k,
                        label=g["label"],
                        feasible=f.get("verdict") == "feasible",
                        reason=f.get("reason"),
                        detail=f.get("detail"),
                        q=_arr(f["q"]) if f.get("q") is not None else None,
                        pregrasp_q=_arr(f["pregrasp_q"]) if f.get("pregrasp_q") is not None else None,
                        tool_mu_required=f.get("tool_mu_required"),
                    )
                )

    def __iter__(self):
        return iter(self.verdicts)

    def __len__(self) -> int:
        return len(self.verdicts)

    def __getitem__(self, i: int) -> Verdict:
        return self.verdicts[i]

    def to_dict(self) -> Dict[str, Any]:
        """``primgrasp feasible --json`` for the same cloud, camera pose and robot."""
        return _json.loads(self._text)


def feasible(
    scene: Scene,
    robot: Optional[Robot] = None,
    seed: int = 0,
    budget_ms: float = 50.0,
    pregrasp: float = 0.1,
) -> Feasibility:
    """Every grasp's feasibility on ``robot``: reach, IK within ``budget_ms``, collisions at the
    grasp and at the pre-grasp ``pregrasp`` m back, each rejection with its reason. Releases
    the GIL."""
    return Feasibility(_core.feasible(scene._core, robot, seed, budget_ms, pregrasp))


class Plan:
    """A pick trajectory (plan.json, shaped like trajectory_msgs/JointTrajectory)."""

    def __init__(self, text: str, attempts: Sequence[Tuple[int, int, str, str]] = ()):
        self._text = text
        d = _json.loads(text)
        self.joint_names: List[str] = d["joint_names"]
        pts = d["points"]
        self.positions: np.ndarray = _arr([p["positions"] for p in pts])
        """T x n joint positions, rad (the first is the start, exactly)."""
        self.velocities: np.ndarray = _arr([p["velocities"] for p in pts])
        self.accelerations: np.ndarray = _arr([p["accelerations"] for p in pts])
        self.times: np.ndarray = _arr([p["time_from_start"] for p in pts])
        self.pregrasp_index: int = d["pregrasp_index"]
        self.grasp_index: int = d["grasp_index"]
        self.lift_index: int = d["lift_index"]
        self.gripper: List[Dict[str, Any]] = d["gripper"]
        self.grasp: Grasp = Grasp._from(d["grasp"])
        self.executed_grasp: np.ndarray = _arr(d["executed_grasp"]["pose"])
        """The tool pose FK reaches at ``grasp_index``, 4x4 (inside the grasp's TSR)."""
        self.velocity_limits: np.ndarray = _arr(d["velocity_limits"])
        self.executed_mu_required: Optional[float] = d.get("stats", {}).get("executed_mu_required")
        """The friction coefficient the grasp needs as the trajectory executes it (at
        ``executed_grasp``; ``grasp.mu_required`` is the nominal pose's). ``None`` where the
        score says it cannot hold, or in plan files written before it."""
        self.attempts: List[Tuple[int, int, str, str]] = list(attempts)
        """Every grasp tried before this one: (object_id, grasp_index, label, outcome)."""

    def to_dict(self) -> Dict[str, Any]:
        """plan.json, as ``primgrasp pick --out`` writes it."""
        return _json.loads(self._text)

    def to_json(self) -> str:
        return self._text

    def save(self, path: str) -> None:
        """Writes plan.json to ``path`` atomically (no partial file)."""
        _core.write_atomic(str(path), self._text)

    def __len__(self) -> int:
        return len(self.times)

    def __repr__(self) -> str:
        return (
            f"Plan({len(self)} points, {self.times[-1]:.2f} s, object {self.grasp.object_id} "
            f"grasp {self.grasp.label!r}, grasp_index {self.grasp_index})"
        )


def _pose_arg(p: Optional[PoseLike]):
    if p is None:
        return None
    return np.asarray(p, dtype=np.float64)


def pick(
    cloud: Cloud,
    base_from_camera: PoseLike,
    robot: Optional[Robot] = None,
    start: Union[None, str, Sequence[float], np.ndarray] = None,
    seed: int = 0,
    velocity_scale: float = 1.0,
    target: Optional[Tuple[float, float]] = None,
) -> Plan:
    """Plans a pick from one cloud, as ``primgrasp pick --cloud``: detection, feasibility,
    RRT-Connect (OMPL) to the pre-grasp, the approach, the close (as long as the fingers need),
    the lift, QP smoothing and timing to the velocity limits x ``velocity_scale``.

    ``start``: a named configuration ("Home", the default) or joint values as the robot reports
    them (continuous joints are not wrapped). ``target``: the table point (x, y) whose nearest
    object to pick. The same ``seed`` gives the same plan, in any thread or process. Raises
    PlanningError (``.attempts``: every grasp's outcome) when nothing can be picked, and
    PlanningError (``.attempts`` empty) before any work when OMPL's library cannot be loaded (it is
    loaded at the first pick, not on import). Releases the GIL.
    """
    if start is not None and not isinstance(start, str):
        start = [float(v) for v in np.asarray(start, dtype=np.float64).ravel()]
    text, attempts = _core.pick(
        cloud, _pose_arg(base_from_camera), robot, start, seed, velocity_scale,
        None if target is None else (float(target[0]), float(target[1])),
    )
    return Plan(text, attempts)


@dataclass(frozen=True)
class ValidationReport:
    """What ``validate`` found: ``ok`` when ``problems`` is empty. ``min_clearance_m`` is the
    least distance of any moving link to an obstacle at a sample (``min_clearance``: where, as
    ``{"distance_m", "index", "link", "obstacle"}``), ``guaranteed_clearance_m`` the least one
    guaranteed between the samples too; ``margin_m`` the margin checked."""

    problems: List[str]
    margin_m: float = 0.005
    min_clearance: Optional[Dict[str, Any]] = None
    guaranteed_clearance_m: Optional[float] = None
    queries: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def min_clearance_m(self) -> Optional[float]:
        return None if self.min_clearance is None else float(self.min_clearance["distance_m"])

    def __bool__(self) -> bool:
        return self.ok

    def to_dict(self) -> Dict[str, Any]:
        """``primgrasp validate --json``'s report, and ``valid``."""
        return {
            "valid": self.ok,
            "problems": list(self.problems),
            "margin_m": self.margin_m,
            "min_clearance": self.min_clearance,
            "guaranteed_clearance_m": self.guaranteed_clearance_m,
            "queries": self.queries,
        }


def validate(
    plan: Union[Plan, str, Dict[str, Any]],
    cloud: Cloud,
    base_from_camera: PoseLike,
    robot: Optional[Robot] = None,
    seed: int = 0,
    margin_m: float = 0.005,
) -> ValidationReport:
    """Checks a plan against the world detected in ``cloud`` with the independent validator, as
    ``primgrasp validate``: joint names, URDF limits, velocity and acceleration limits, and every
    moving link at least ``margin_m`` from the table and the objects along the whole motion
    (between the samples too). ``plan``: a Plan, plan.json's text or its dict. Releases the
    GIL."""
    if isinstance(plan, Plan):
        text = plan.to_json()
    elif isinstance(plan, dict):
        text = _json.dumps(plan)
    else:
        text = str(plan)
    r = _json.loads(
        _core.validate(text, cloud, _pose_arg(base_from_camera), robot, seed, float(margin_m))
    )
    return ValidationReport(
        problems=list(r["problems"]),
        margin_m=float(r["margin_m"]),
        min_clearance=r.get("min_clearance"),
        guaranteed_clearance_m=r.get("guaranteed_clearance_m"),
        queries=int(r.get("queries", 0)),
    )


class IntentTracker:
    """Shared-control intent (the paper's section V): which of the scene's grasps the operator
    is heading for, from the tool's poses over time."""

    def __init__(self, scene: Scene, mode: str = "bayes"):
        self._core = _core.IntentTracker(scene._core.json, mode)

    @property
    def names(self) -> List[str]:
        """The grasps' names (``object N primitive label``), in the scene's order."""
        return self._core.names

    @property
    def best(self) -> int:
        """The index of the most likely grasp."""
        return self._core.best

    def update(self, tool_pose: PoseLike, t: float) -> np.ndarray:
        """Feeds the tool pose at time ``t`` (s): ``[x, y, z, qx, qy, qz, qw]`` or 4x4. Returns
        every grasp's confidence, in the scene's order."""
        p = np.asarray(tool_pose, dtype=np.float64)
        if p.shape == (4, 4):
            p = _matrix_to_xyzw(p)
        return self._core.update(float(t), [float(v) for v in p.ravel()])


def _matrix_to_xyzw(m: np.ndarray) -> np.ndarray:
    r = m[:3, :3]
    tr = np.trace(r)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    return np.array([m[0, 3], m[1, 3], m[2, 3], x, y, z, w])
