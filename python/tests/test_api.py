"""The Python API against the CLI, ground truth and itself."""

from __future__ import annotations

import concurrent.futures
import threading
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

import primgrasp as pg
from conftest import ROOT, run, strip_times


def pose_arg(p):
    return ",".join(repr(float(v)) for v in p)


def test_detect_to_dict_equals_the_cli_json_on_synthetic_scenes(synthetic):
    for name, pcd, pose in synthetic:
        cli = json.loads(run("detect", str(pcd), "--camera-pose", pose_arg(pose), "--json", "--quiet").stdout)
        scene = pg.detect(pg.load_cloud(str(pcd)), base_from_camera=pose)
        assert strip_times(scene.to_dict()) == strip_times(cli), name
        assert len(scene.objects) == len(cli["objects"]) >= 1


def test_detect_to_dict_equals_the_cli_json_on_the_real_clouds(real_clouds):
    for pcd in real_clouds:
        cli = json.loads(run("detect", str(pcd), "--json", "--quiet").stdout)
        scene = pg.detect(pg.load_cloud(str(pcd)))
        assert strip_times(scene.to_dict()) == strip_times(cli), pcd.name


def test_the_detected_primitives_match_the_synthetic_ground_truth(synthetic, tmp_path):
    # four_objects.toml: its truth names each object's primitive; every one is detected with
    # its class, and each grasp pose is a proper 4x4 rigid transform.
    name, pcd, pose = synthetic[0]
    truth = tmp_path / "t.json"
    run("synth", str(ROOT / "scenes" / name), "--out", str(tmp_path / "x.pcd"), "--truth", str(truth), "--seed", "3", "--quiet")
    want = sorted(o["primitive"] for o in json.loads(truth.read_text())["objects"])
    scene = pg.detect(pg.load_cloud(str(pcd)), base_from_camera=pose)
    assert sorted(o.primitive for o in scene.objects) == want
    for o in scene.objects:
        for g in o.grasps:
            r = g.pose[:3, :3]
            assert g.pose.shape == (4, 4)
            assert np.allclose(r @ r.T, np.eye(3), atol=1e-6)
            assert np.allclose(g.pose[3], [0, 0, 0, 1])
            assert np.allclose(g.pose[:3, 3], g.position, atol=1e-9)


def test_an_organized_numpy_cloud_detects_as_its_pcd_file(synthetic):
    name, pcd, pose = synthetic[1]
    from_file = pg.load_cloud(str(pcd))
    xyz = from_file.xyz
    assert xyz.shape == (from_file.height, from_file.width, 3) and xyz.dtype == np.float32
    assert from_file.is_organized and np.isnan(xyz).any()
    for arr in (xyz, xyz.astype(np.float64), np.ascontiguousarray(xyz[:, :, :])):
        c = pg.Cloud.from_numpy(arr, rgb=from_file.rgb)
        assert (c.width, c.height) == (from_file.width, from_file.height)
        a = strip_times(pg.detect(c, base_from_camera=pose).to_dict())
        b = strip_times(pg.detect(from_file, base_from_camera=pose).to_dict())
        assert a == b, f"{name}: {arr.dtype}"
    # (N, 3): unorganized, same points.
    flat = pg.Cloud.from_numpy(xyz.reshape(-1, 3))
    assert flat.height == 1 and len(flat) == xyz.shape[0] * xyz.shape[1]
    assert flat.finite_count == from_file.finite_count


def test_every_error_type_carries_the_cli_sentence(tmp_path):
    missing = tmp_path / "missing.pcd"
    with pytest.raises(pg.FileError) as e:
        pg.load_cloud(str(missing))
    assert isinstance(e.value, OSError) and isinstance(e.value, pg.Error)
    cli = run("detect", str(missing), "--quiet", check=False)
    assert cli.returncode != 0
    assert cli.stderr.strip() == "error: " + str(e.value)

    bad = tmp_path / "bad.pcd"
    bad.write_text("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n")
    with pytest.raises(pg.InputError) as e:
        pg.load_cloud(str(bad))
    assert isinstance(e.value, ValueError)
    cli = run("detect", str(bad), "--quiet", check=False)
    assert cli.stderr.strip() == "error: " + str(e.value)
    assert "bad.pcd" in str(e.value)

    with pytest.raises(pg.InputError, match=r"xyz: shape \[5, 2\]"):
        pg.Cloud.from_numpy(np.zeros((5, 2)))
    with pytest.raises(pg.InputError, match="float32 or float64"):
        pg.Cloud.from_numpy(np.zeros((5, 3), dtype=np.int32))
    with pytest.raises(pg.InputError, match="infinite"):
        pg.Cloud.from_numpy(np.full((5, 3), np.inf))
    with pytest.raises(pg.InputError, match="no points"):
        pg.Cloud.from_numpy(np.zeros((0, 3)))
    # All NaN: no table to find.
    with pytest.raises(pg.InputError) as e:
        pg.detect(pg.Cloud.from_numpy(np.full((100, 3), np.nan)))
    assert str(e.value)
    with pytest.raises(pg.InputError, match="base_from_camera"):
        pg.detect(pg.Cloud.from_numpy(np.zeros((3, 3))), base_from_camera=[1, 2, 3])
    with pytest.raises(pg.InputError, match="no named configuration|not a named|Nowhere"):
        pg.Robot.load().named("Nowhere")
    with pytest.raises(pg.FileError):
        pg.Robot.load(str(tmp_path / "no_robot"))


def test_planning_error_lists_every_grasp_tried(tmp_path):
    # scenes/pick/out_of_reach.toml: the target, the can 1 m out, is beyond the MICO's reach.
    scene = ROOT / "scenes" / "pick" / "out_of_reach.toml"
    cli = run("pick", str(scene), "--quiet", check=False)
    assert cli.returncode != 0 and "nothing can be picked" in cli.stderr
    pcd, pose = _pick_scene_scan(scene, tmp_path)
    with pytest.raises(pg.PlanningError) as e:
        pg.pick(pg.load_cloud(str(pcd)), pose, seed=0, target=(1.0, -0.1))
    assert isinstance(e.value, RuntimeError) and "nothing can be picked" in str(e.value)
    assert e.value.attempts and all(len(a) == 4 for a in e.value.attempts)
    assert all(a[3].startswith("out_of_reach") for a in e.value.attempts), e.value.attempts


def _pick_scene_scan(scene: Path, tmp_path: Path):
    """The synthetic scan a pick scene file names, rendered with its own seed."""
    import tomllib  # Python >= 3.11; the tests run on the CI's 3.11

    spec = tomllib.loads(scene.read_text())
    synth = scene.parent / spec["cloud"]["synth"]
    seed = spec.get("planner", {}).get("seed", spec.get("cloud", {}).get("seed", 0))
    pcd, truth = tmp_path / (scene.stem + ".pcd"), tmp_path / (scene.stem + ".json")
    run("synth", str(synth), "--out", str(pcd), "--truth", str(truth), "--seed", str(seed), "--quiet")
    return pcd, json.loads(truth.read_text())["base_from_camera"]


def test_the_same_seed_gives_the_same_plan_as_the_cli(synthetic, tmp_path):
    name, pcd, pose = synthetic[1]
    cloud = pg.load_cloud(str(pcd))
    a = pg.pick(cloud, pose, start="Home", seed=5)
    b = pg.pick(cloud, pose, start="Home", seed=5)
    assert a.to_dict() == b.to_dict()
    out = tmp_path / "plan.json"
    run("pick", "--cloud", str(pcd), "--camera-pose", pose_arg(pose), "--seed", "5", "--out", str(out), "--quiet")
    assert a.to_dict() == json.loads(out.read_text())
    # The plan as numpy: rest at both ends, the start exactly, the grasp FK = executed_grasp.
    robot = pg.Robot.load()
    assert a.positions.shape == (len(a), 6) and a.times[0] == 0.0
    assert np.array_equal(a.positions[0], robot.named("Home"))
    assert np.allclose(a.velocities[0], 0) and np.allclose(a.velocities[-1], 0)
    assert np.allclose(robot.fk(a.positions[a.grasp_index]), a.executed_grasp, atol=1e-5)
    # What the executed grasp needs is scored; at the nominal pose it is the grasp's own score.
    assert a.executed_mu_required is not None and a.executed_mu_required >= 0.0
    if a.grasp.mu_required is not None and np.allclose(a.executed_grasp, a.grasp.pose, atol=1e-6):
        assert abs(a.executed_mu_required - a.grasp.mu_required) < 1e-3
    assert 0 < a.pregrasp_index < a.grasp_index < a.lift_index == len(a) - 1
    # Validated, and a tampered copy is not.
    report = pg.validate(a, cloud, pose)
    assert report.ok and report.margin_m == 0.005
    # Every moving link keeps the margin along the whole motion; the bound between samples is
    # never above the least clearance at a sample; the same report as `validate --json`.
    assert report.guaranteed_clearance_m >= 0.005
    assert report.guaranteed_clearance_m <= report.min_clearance_m
    assert report.min_clearance["link"].startswith("m1n6s200_link")
    cli = json.loads(run("validate", "--cloud", str(pcd), "--camera-pose", pose_arg(pose), str(out), "--json").stdout)
    assert {k: v for k, v in report.to_dict().items() if k != "valid"} == cli
    with pytest.raises(pg.InputError, match="margin_m = -1"):
        pg.validate(a, cloud, pose, margin_m=-1.0)
    bad = a.to_dict()
    bad["points"][a.grasp_index // 2]["positions"][1] += 1.0
    assert not pg.validate(bad, cloud, pose).ok
    a.save(str(tmp_path / "saved.json"))
    assert json.loads((tmp_path / "saved.json").read_text()) == a.to_dict()


def test_feasible_to_dict_equals_the_cli_json(synthetic):
    name, pcd, pose = synthetic[0]
    cli = json.loads(run("feasible", str(pcd), "--camera-pose", pose_arg(pose), "--json", "--quiet").stdout)
    scene = pg.detect(pg.load_cloud(str(pcd)), base_from_camera=pose)
    f = pg.feasible(scene)
    got = strip_times(f.to_dict())
    want = strip_times(cli)
    # IK times differ from run to run; everything else is equal.
    for d in (got, want):
        for o in d["objects"]:
            for g in o.get("grasps", []):
                g.get("feasibility", {}).pop("ms", None)
    assert got == want
    assert len(f) == sum(len(o.grasps) for o in scene.objects)
    assert any(v.feasible for v in f)
    # A feasible grasp carries the friction it needs where the arm holds it; a rejected one none.
    for v in f:
        if v.feasible:
            assert v.tool_mu_required is None or v.tool_mu_required > 0.0
        else:
            assert v.tool_mu_required is None
    assert any(v.tool_mu_required is not None for v in f)


def test_four_threads_detect_identically_and_detection_releases_the_gil(synthetic):
    clouds = [(pg.load_cloud(str(p)), pose) for _, p, pose in synthetic]

    def one(i):
        c, pose = clouds[i % len(clouds)]
        return strip_times(pg.detect(c, base_from_camera=pose).to_dict())

    serial = [one(i) for i in range(8)]
    with concurrent.futures.ThreadPoolExecutor(4) as ex:
        parallel = list(ex.map(one, range(8)))
    assert parallel == serial
    # The GIL is released during detection: while another thread is inside detect, this one
    # runs. Held, it could run only at the call's ends (a pending switch is honoured at the
    # first bytecode boundary), never in the middle fifth of a call. Counted, not timed: a
    # wall-clock speed-up on a shared 2-core machine is a benchmark's business, not a test's.
    calls = []
    done = threading.Event()
    c, pose = clouds[0]

    def worker():
        for _ in range(4):
            t0 = time.perf_counter()
            pg.detect(c, base_from_camera=pose)
            calls.append((t0, time.perf_counter()))
        done.set()

    t = threading.Thread(target=worker)
    ticks = []
    t.start()
    while not done.is_set():
        ticks.append(time.perf_counter())
    t.join()
    middle = 0
    for t0, t1 in calls:
        lo, hi = t0 + 0.4 * (t1 - t0), t1 - 0.4 * (t1 - t0)
        middle += sum(lo < x < hi for x in ticks)
    assert middle > 100, (middle, calls[:1], len(ticks))


def test_intent_tracker_is_confident_in_the_grasp_approached(synthetic):
    name, pcd, pose = synthetic[0]
    scene = pg.detect(pg.load_cloud(str(pcd)), base_from_camera=pose)
    tracker = pg.IntentTracker(scene)
    grasps = [g for o in scene.objects for g in o.grasps]
    assert len(tracker.names) == len(grasps)
    goal = grasps[-1]
    start = np.array([0.2, 0.3, 0.5])
    end = goal.position
    p = None
    for k in range(60):
        s = k / 59
        m = np.eye(4)
        m[:3, :3] = goal.pose[:3, :3]
        m[:3, 3] = start + (end - start) * (10 * s**3 - 15 * s**4 + 6 * s**5)
        p = tracker.update(m, t=0.05 * k)
    assert p.shape == (len(grasps),)
    assert math.isclose(float(p.sum()), 1.0, rel_tol=1e-6)
    assert tracker.best == len(grasps) - 1, (tracker.names, p)
    with pytest.raises(pg.InputError, match="mode"):
        pg.IntentTracker(scene, mode="psychic")


def _record_example() -> Path:
    # Built by `cargo test --workspace` (which ./x test runs first), as target/debug/examples.
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "examples" / "record"
        if p.is_file():
            return p
    pytest.fail("target/*/examples/record is not built: run `cargo test --workspace` (./x test) first")


def test_a_ros_recording_loads_and_detects_as_its_pcd(synthetic, tmp_path):
    name, pcd, pose = synthetic[0]
    rec = tmp_path / "run.mcap"
    import subprocess

    subprocess.run([str(_record_example()), str(rec), str(pcd), str(pcd)], check=True, capture_output=True)
    from_rec = pg.load_cloud(str(rec), message=1)
    from_pcd = pg.load_cloud(str(pcd))
    assert (from_rec.width, from_rec.height) == (from_pcd.width, from_pcd.height)
    assert np.array_equal(np.nan_to_num(from_rec.xyz, nan=-9.0), np.nan_to_num(from_pcd.xyz, nan=-9.0))
    a = strip_times(pg.detect(from_rec, base_from_camera=pose).to_dict())
    b = strip_times(pg.detect(from_pcd, base_from_camera=pose).to_dict())
    assert a == b, name
    with pytest.raises(pg.InputError) as e:
        pg.load_cloud(str(rec), message=2)
    assert str(e.value) == f"{rec}: topic /camera/depth/points has 2 messages; --message 2 is past the last (they count from 0)"
    with pytest.raises(pg.InputError) as e:
        pg.load_cloud(str(rec), topic="/other")
    assert "no PointCloud2 topic \"/other\"" in str(e.value)


def _rosbags():
    """The `rosbags` package (PyPI; pure Python; installed by ./x test): a third party's ROS 1
    bag reader and writer, to check ours against."""
    try:
        from rosbags.rosbag1 import Reader, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:  # pragma: no cover - the test environment installs it
        msg = f"the rosbags package is not installed ({e}); ./x test installs it"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return Reader, Writer, get_typestore(Stores.ROS1_NOETIC)


def test_a_ros1_bag_written_by_rosbags_loads_as_its_pcd(synthetic, tmp_path):
    """A bag a third party wrote (the `rosbags` library, as `rosbag record` lays it out), with
    stored, bz2 and lz4 chunks, loads point for point as the PCD it was made from; and the bag
    our `record` example writes reads back through `rosbags`, message for message."""
    Reader, Writer, ts = _rosbags()
    name, pcd, pose = synthetic[1]
    cloud = pg.load_cloud(str(pcd))
    PC2 = ts.types["sensor_msgs/msg/PointCloud2"]
    PF = ts.types["sensor_msgs/msg/PointField"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    xyz = np.ascontiguousarray(cloud.xyz, dtype=np.float32)
    fields = [PF(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    for comp in (None, "bz2", "lz4"):
        bag = tmp_path / f"scan-{comp}.bag"
        w = Writer(bag)
        if comp:
            w.set_compression(getattr(Writer.CompressionFormat, comp.upper()))
        with w:
            conn = w.add_connection("/camera/depth/points", PC2.__msgtype__, typestore=ts)
            for k, pts in enumerate((xyz[:10], xyz)):
                h, wd = (1, 10) if k == 0 else (cloud.height, cloud.width)
                msg = PC2(
                    header=Header(seq=k, stamp=Time(sec=100 + k, nanosec=0), frame_id="camera_depth_optical_frame"),
                    height=h, width=wd, fields=fields, is_bigendian=False, point_step=12, row_step=12 * wd,
                    data=np.frombuffer(pts.tobytes(), dtype=np.uint8), is_dense=False,
                )
                w.write(conn, (100 + k) * 10**9, ts.serialize_ros1(msg, PC2.__msgtype__))
        got = pg.load_cloud(str(bag), message=1)
        assert (got.width, got.height) == (cloud.width, cloud.height), comp
        assert np.array_equal(np.nan_to_num(got.xyz, nan=-9.0), np.nan_to_num(cloud.xyz, nan=-9.0)), comp
        first = pg.load_cloud(str(bag))
        assert (first.width, first.height) == (10, 1), comp
        with pytest.raises(pg.InputError) as e:
            pg.load_cloud(str(bag), message=2)
        assert str(e.value) == f"{bag}: topic /camera/depth/points has 2 messages; --message 2 is past the last (they count from 0)"
        a = strip_times(pg.detect(got, base_from_camera=pose).to_dict())
        b = strip_times(pg.detect(cloud, base_from_camera=pose).to_dict())
        assert a == b, comp
    # Ours, read by theirs.
    ours = tmp_path / "ours.bag"
    import subprocess

    subprocess.run([str(_record_example()), str(ours), "--bz2", str(pcd), str(pcd)], check=True, capture_output=True)
    with Reader(ours) as r:
        assert [(c.topic, c.msgtype, c.digest) for c in r.connections] == [
            ("/camera/depth/points", "sensor_msgs/msg/PointCloud2", "1158d486dd51d683ce2f1be655c3c181")
        ]
        msgs = [ts.deserialize_ros1(raw, c.msgtype) for c, _, raw in r.messages()]
    assert len(msgs) == 2
    m = msgs[1]
    assert (m.width, m.height, m.header.frame_id) == (cloud.width, cloud.height, "camera_depth_optical_frame")
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1_700_000_000, 100_000_000)
    theirs = np.frombuffer(m.data.tobytes(), dtype=np.uint8).reshape(-1, m.point_step)
    x = theirs[:, :12].copy().view(np.float32).reshape(-1, 3)
    assert np.array_equal(np.nan_to_num(x, nan=-9.0), np.nan_to_num(xyz.reshape(-1, 3), nan=-9.0))


def _quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz]


def _rotate(q, v):
    p = _quat_mul(_quat_mul(q, [v[0], v[1], v[2], 0.0]), [-q[0], -q[1], -q[2], q[3]])
    return p[:3]


def test_the_camera_pose_comes_from_a_bags_tf_static_written_by_rosbags(synthetic, tmp_path):
    """/tf_static as `rosbags` serializes a tf2_msgs/TFMessage: root → camera_link →
    camera_depth_optical_frame, whose product is the scan's ground-truth pose; the pose read
    back is that product, and detection with it finds what the ground-truth pose finds."""
    Reader, Writer, ts = _rosbags()
    name, pcd, pose = synthetic[0]
    cloud = pg.load_cloud(str(pcd))
    from rosbags.typesys import get_types_from_msg

    if "tf2_msgs/msg/TFMessage" not in ts.types:  # its ROS 1 store lacks tf2_msgs
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms\n", "tf2_msgs/msg/TFMessage"))
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    TS, TF = T["geometry_msgs/msg/TransformStamped"], T["tf2_msgs/msg/TFMessage"]
    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Tr = T["geometry_msgs/msg/Transform"]
    PC2, PF = T["sensor_msgs/msg/PointCloud2"], T["sensor_msgs/msg/PointField"]
    # link_from_optical: the optical frame's usual rotation under a camera_link, 15 mm aside.
    s = math.sqrt(0.5)
    q_lo = _quat_mul([0.0, 0.0, -s, s], [-s, 0.0, 0.0, s])
    t_lo = [0.0, 0.015, 0.0]
    # root_from_link = base_from_optical · optical_from_link.
    q_bo, t_bo = list(pose[3:]), list(pose[:3])
    q_ol = [-q_lo[0], -q_lo[1], -q_lo[2], q_lo[3]]
    t_ol = [-c for c in _rotate(q_ol, t_lo)]
    q_rl = _quat_mul(q_bo, q_ol)
    t_rl = [a + b for a, b in zip(t_bo, _rotate(q_bo, t_ol))]
    stamp = Time(sec=200, nanosec=0)

    def ts_(parent, child, t, q):
        return TS(header=Header(seq=0, stamp=stamp, frame_id=parent), child_frame_id=child,
                  transform=Tr(translation=V3(x=t[0], y=t[1], z=t[2]), rotation=Q(x=q[0], y=q[1], z=q[2], w=q[3])))

    bag = tmp_path / "tf.bag"
    xyz = np.ascontiguousarray(cloud.xyz, dtype=np.float32)
    fields = [PF(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    with Writer(bag) as w:
        ctf = w.add_connection("/tf_static", TF.__msgtype__, typestore=ts, latching=1)
        cpc = w.add_connection("/camera/depth/points", PC2.__msgtype__, typestore=ts)
        msg = TF(transforms=[ts_("root", "camera_link", t_rl, q_rl),
                             ts_("camera_link", "camera_depth_optical_frame", t_lo, q_lo)])
        w.write(ctf, 200 * 10**9, ts.serialize_ros1(msg, TF.__msgtype__))
        pc = PC2(header=Header(seq=0, stamp=stamp, frame_id="camera_depth_optical_frame"),
                 height=cloud.height, width=cloud.width, fields=fields, is_bigendian=False, point_step=12,
                 row_step=12 * cloud.width, data=np.frombuffer(xyz.tobytes(), dtype=np.uint8), is_dense=False)
        w.write(cpc, 200 * 10**9, ts.serialize_ros1(pc, PC2.__msgtype__))
    got = pg.camera_pose_from_tf(str(bag))
    assert np.allclose(got[:3], pose[:3], atol=1e-9), (got, pose)
    # The same rotation (q and −q are one).
    assert abs(abs(float(np.dot(got[3:], pose[3:]))) - 1.0) < 1e-9, (got, pose)
    a = pg.detect(pg.load_cloud(str(bag)), base_from_camera=got).to_dict()
    b = pg.detect(cloud, base_from_camera=pose).to_dict()
    assert [o["primitive"] for o in a["objects"]] == [o["primitive"] for o in b["objects"]]
    with pytest.raises(pg.InputError) as e:
        pg.camera_pose_from_tf(str(bag), frame="world")
    assert "no /tf or /tf_static chain from world to camera_depth_optical_frame" in str(e.value)
    with pytest.raises(pg.InputError) as e:
        pg.camera_pose_from_tf(str(pcd))
    assert "this is not a recording (.mcap, .bag, .db3 or a ROS 2 bag folder)" in str(e.value)


def test_a_ros2_bag_folder_written_by_rosbags_loads_as_its_pcd(synthetic, tmp_path):
    """ROS 2 bags as `ros2 bag record` lays them out, written by `rosbags`: a folder with
    metadata.yaml and its storage file, SQLite (.db3, Humble's default) or MCAP (Jazzy's), with
    messages stored plain, each zstd-compressed, or the whole file zstd-compressed
    (`--compression-mode file`: run_0.db3.zstd); the folder, or its storage file alone, loads
    point for point as the PCD."""
    try:
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:  # pragma: no cover - the test environment installs it
        if os.environ.get("CI") == "true":
            pytest.fail(f"the rosbags package is not installed ({e})")
        pytest.skip(f"the rosbags package is not installed ({e})")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    name, pcd, pose = synthetic[2]
    cloud = pg.load_cloud(str(pcd))
    PC2, PF = ts.types["sensor_msgs/msg/PointCloud2"], ts.types["sensor_msgs/msg/PointField"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    xyz = np.ascontiguousarray(cloud.xyz, dtype=np.float32)
    fields = [PF(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate("xyz")]
    want = np.nan_to_num(cloud.xyz, nan=-9.0)
    for storage in (StoragePlugin.SQLITE3, StoragePlugin.MCAP):
        for compressed in (None, CompressionMode.MESSAGE, CompressionMode.FILE):
            if compressed == CompressionMode.MESSAGE and storage == StoragePlugin.MCAP:
                continue  # MCAP storage compresses its chunks instead (read as any MCAP)
            folder = tmp_path / f"run-{storage.name}-{compressed}"
            w = Writer(folder, version=8, storage_plugin=storage)
            if compressed is not None:
                w.set_compression(compressed, CompressionFormat.ZSTD)
            with w:
                c = w.add_connection("/camera/depth/points", PC2.__msgtype__, typestore=ts)
                for k in range(2):
                    msg = PC2(
                        header=Header(stamp=Time(sec=300 + k, nanosec=0), frame_id="camera_depth_optical_frame"),
                        height=cloud.height, width=cloud.width, fields=fields, is_bigendian=False, point_step=12,
                        row_step=12 * cloud.width, data=np.frombuffer((xyz + k).tobytes(), dtype=np.uint8), is_dense=False,
                    )
                    w.write(c, (300 + k) * 10**9, ts.serialize_cdr(msg, PC2.__msgtype__))
            got = pg.load_cloud(str(folder))
            assert np.array_equal(np.nan_to_num(got.xyz, nan=-9.0), want), (storage, compressed)
            second = pg.load_cloud(str(folder), message=1)
            assert np.allclose(np.nan_to_num(second.xyz, nan=-8.0), np.nan_to_num(cloud.xyz + 1, nan=-8.0)), (storage, compressed)
            files = sorted(p for p in folder.iterdir() if p.name != "metadata.yaml")
            assert len(files) == 1, files
            if compressed == CompressionMode.FILE:
                assert files[0].name.endswith(".zstd"), files
            alone = pg.load_cloud(str(files[0]))
            assert np.array_equal(np.nan_to_num(alone.xyz, nan=-9.0), want), (storage, compressed)
            a = strip_times(pg.detect(got, base_from_camera=pose).to_dict())
            b = strip_times(pg.detect(cloud, base_from_camera=pose).to_dict())
            assert a == b, (storage, compressed)
