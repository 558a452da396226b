#!/usr/bin/env python3
"""Side-by-side segmentation times: primgrasp against the PCL reference pipeline.

Usage (from the repo root, after running both):
  primgrasp bench segment --json > target/primgrasp_bench.jsonl
  python3 scripts/pcl_side_by_side.py target/primgrasp_bench.jsonl target/pcl_anchor/default target/pcl_anchor/tuned

PCL's segmentation is its stages 0-4 (finite filter, voxel grid, plane RANSAC, above-plane
extraction, Euclidean clusters, radius outlier removal, MLS); its normals and model fits belong to
the detection issue and are left out. Load time is excluded on both sides. Each figure is the
median of the runs in the files.
"""
import json, statistics, sys
from pathlib import Path

SEG = ["finite_filter", "voxel_grid", "plane_segmentation", "above_plane", "clustering", "outlier_removal", "mls_smoothing"]

def pcl_medians(folder):
    out = {}
    for f in sorted(Path(folder).glob("*.jsonl")):
        runs = [json.loads(l) for l in f.read_text().splitlines() if l.strip()]
        out[f.stem] = statistics.median(sum(r["timings_ms"].get(k, 0.0) for k in SEG) for r in runs)
    return out

def main():
    if len(sys.argv) < 3:
        print(__doc__)
        sys.exit(2)
    ours = {}
    for l in Path(sys.argv[1]).read_text().splitlines():
        r = json.loads(l)
        ours[Path(r["input"]).stem] = r
    pcl = [(Path(p).name, pcl_medians(p)) for p in sys.argv[2:]]
    head = "| cloud | primgrasp (ms) | " + " | ".join(f"PCL {n} (ms) | ratio" for n, _ in pcl) + " |"
    print(head)
    print("|" + "---|" * (2 + 2 * len(pcl)))
    ratios = {n: [] for n, _ in pcl}
    for name in sorted(ours):
        if name == "synthetic":
            continue
        o = ours[name]["total_ms"]
        cells = []
        for n, m in pcl:
            if name in m:
                ratios[n].append(m[name] / o)
                cells.append(f"{m[name]:.0f} | {m[name] / o:.0f}×")
            else:
                cells.append("– | –")
        print(f"| {name} | {o:.1f} | " + " | ".join(cells) + " |")
    print("| **median ratio** | | " + " | ".join(f"| **{statistics.median(r):.0f}×**" if r else "| –" for r in ratios.values()) + " |")

if __name__ == "__main__":
    main()
