"""From a cloud to a pick plan through the Python API, and the grasp it picks.

    python examples/python/pick.py [CLOUD.pcd x,y,z,qx,qy,qz,qw]

Without arguments it renders the default pick scene (scenes/tabletop_three.toml) with the CLI's
`synth` first, which also prints the camera pose.
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import primgrasp as pg

root = Path(__file__).resolve().parents[2]
if len(sys.argv) == 3:
    cloud_path, pose = sys.argv[1], [float(v) for v in sys.argv[2].split(",")]
else:
    tmp = Path(tempfile.mkdtemp())
    cloud_path, truth = str(tmp / "scan.pcd"), tmp / "truth.json"
    exe = root / "target" / "release" / "primgrasp"
    cmd = [str(exe)] if exe.is_file() else ["cargo", "run", "-q", "--release", "-p", "primgrasp", "--"]
    subprocess.run(cmd + ["synth", str(root / "scenes" / "tabletop_three.toml"), "--out", cloud_path, "--truth", str(truth), "--quiet"], check=True, cwd=root)
    pose = json.loads(truth.read_text())["base_from_camera"]

cloud = pg.load_cloud(cloud_path)
robot = pg.Robot.load()
scene = pg.detect(cloud, base_from_camera=pose, robot=robot)
print(scene, f"in {scene.detect_ms:.1f} ms")
for o in scene.objects:
    print(f"  object {o.id}: {o.primitive}, {len(o.grasps)} grasps")
try:
    plan = pg.pick(cloud, pose, robot=robot, start="Home", seed=1)
except pg.PlanningError as e:
    print(e)
    for obj, k, label, outcome in e.attempts:
        print(f"  object {obj} grasp {k} ({label}): {outcome}")
    sys.exit(1)
print(plan)
g = plan.grasp
print(f"grasp: {g.kind} {g.label!r} of object {g.object_id}, width {g.width * 1e3:.0f} mm, "
      f"needs mu >= {g.mu_required:.2f}" if g.mu_required is not None else "")
print("tool at the grasp (base frame, 4x4):")
print(plan.executed_grasp.round(4))
print("valid:", pg.validate(plan, cloud, pose, robot=robot).ok)
