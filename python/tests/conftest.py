"""Fixtures: the CLI binary (to compare against), synthetic scans rendered by it, and the
shared real clouds (skipped loudly without ../shared; a failure under CI=true)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("PRIMGRASP_SHARED", ROOT.parent / "shared"))
SCENES = ["four_objects.toml", "tabletop_three.toml", "mug_and_lying_can.toml", "stacked.toml"]


def cli() -> Path:
    """The primgrasp binary: $PRIMGRASP_BIN, else target/debug, else target/release."""
    env = os.environ.get("PRIMGRASP_BIN")
    cands = [Path(env)] if env else [ROOT / "target" / "debug" / "primgrasp", ROOT / "target" / "release" / "primgrasp"]
    for c in cands:
        if c.is_file():
            return c
    pytest.fail(f"the primgrasp binary is not built ({', '.join(map(str, cands))}): run `cargo build -p primgrasp` or set PRIMGRASP_BIN")


def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    # From the repository root, as a user runs it: robots/mico is found there.
    return subprocess.run([str(cli()), *args], cwd=ROOT, capture_output=True, text=True, check=check)


def need_shared(what: Path) -> Path:
    if what.exists():
        return what
    msg = f"{what} not found: the shared data sits beside the project (../shared)"
    if os.environ.get("CI") == "true":
        pytest.fail(msg + "; CI=true requires it")
    pytest.skip(msg)


@pytest.fixture(scope="session")
def synthetic(tmp_path_factory):
    """Each synthetic scene rendered once: (name, pcd path, base_from_camera)."""
    out = []
    d = tmp_path_factory.mktemp("scans")
    for name in SCENES:
        pcd = d / (Path(name).stem + ".pcd")
        truth = d / (Path(name).stem + ".json")
        run("synth", str(ROOT / "scenes" / name), "--out", str(pcd), "--truth", str(truth), "--seed", "3", "--quiet")
        pose = json.loads(truth.read_text())["base_from_camera"]
        out.append((name, pcd, pose))
    return out


@pytest.fixture(scope="session")
def real_clouds():
    d = need_shared(SHARED / "data" / "clouds")
    clouds = sorted(p for p in d.glob("*.pcd"))
    if not clouds:
        need_shared(d / "learn33.pcd")
    return clouds


def strip_times(d: dict) -> dict:
    """A detect/feasible JSON without its stage times (they differ between any two runs)."""
    d = dict(d)
    d.pop("timings_ms", None)
    return d
