"""detect through Python against the Rust call inside it, on the same clouds.

    target/pyenv/bin/python python/bench/detect.py [CLOUD.pcd ...]   (./x bench runs it)

For each cloud: the median wall time of `pg.detect(pg.Cloud.from_numpy(xyz, rgb), pose)` (the
numpy conversion, the GIL release, the JSON and the Python result objects included) and the
median of the Rust pipeline's own time inside the same calls (`timings_ms.total`: segmentation
+ shape analysis + grasps). The overhead is their ratio.
"""

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import primgrasp as pg

ROOT = Path(__file__).resolve().parents[2]
RUNS = 15


def clouds():
    if len(sys.argv) > 1:
        return [(Path(p), None) for p in sys.argv[1:]]
    out = []
    tmp = Path(tempfile.mkdtemp())
    exe = ROOT / "target" / "release" / "primgrasp"
    for name in ["four_objects.toml", "tabletop_three.toml"]:
        pcd, truth = tmp / (name + ".pcd"), tmp / (name + ".json")
        subprocess.run([str(exe), "synth", str(ROOT / "scenes" / name), "--out", str(pcd), "--truth", str(truth), "--quiet"], check=True, capture_output=True)
        out.append((pcd, json.loads(truth.read_text())["base_from_camera"]))
    shared = ROOT.parent / "shared" / "data" / "clouds"
    for name in ["learn33.pcd", "test55.pcd", "table_scene_mug_stereo_textured.pcd"]:
        if (shared / name).is_file():
            out.append((shared / name, None))
    return out


print(f"| cloud | Python call, ms | Rust pipeline inside it, ms | overhead |")
print("|---|---:|---:|---:|")
for path, pose in clouds():
    c = pg.load_cloud(str(path))
    xyz, rgb = c.xyz, c.rgb
    walls, rusts = [], []
    for _ in range(RUNS):
        t = time.perf_counter()
        scene = pg.detect(pg.Cloud.from_numpy(xyz, rgb=rgb), base_from_camera=pose)
        walls.append((time.perf_counter() - t) * 1e3)
        rusts.append(scene.to_dict()["timings_ms"]["total"])
    w, r = statistics.median(walls), statistics.median(rusts)
    print(f"| {path.name} | {w:.1f} | {r:.1f} | {100 * (w / r - 1):+.1f} % |")
