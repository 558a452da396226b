#!/usr/bin/env bash
# primgrasp's entry point. On a fresh Debian machine with only the Rust toolchain:
#   ./x demo     build, then run the main job: a pick on the default scene (scenes/pick/three_primitives.toml)
#   ./x test     build, then run the whole test suite (what CI runs): the Rust tests, then the
#                Python package built into a virtual environment (target/pyenv) and its pytest
#   ./x bench    the benchmark tables of the README (prints medians; takes a few minutes)
#   ./x pictures the README's pictures (docs/img; the real-scan ones only with ../shared)
#   ./x bench-clutter  detect on one real scene with 3, 10 and all 14 of its objects (mOSD
#                test55 from ../shared, the others' points removed), one thread and every core
#   ./x soak     1000 random pick scenes, every plan through the independent validator (~4 min;
#                ./x soak --simulate also replays each in physics and counts the picks held, ~10 min)
#   ./x fuzz     every cargo-fuzz target to 10 million executions or 1 hour, whichever comes
#                first (./x fuzz pcd ply: only those; FUZZ_RUNS, FUZZ_SECONDS change the limits)
# Each installs the system packages it needs first (Debian, via apt-get): OMPL 1.5 and the
# Boost libraries it links; `test` also Chromium, for the HTML view's headless test.
set -euo pipefail
cd "$(dirname "$0")"

debian_packages=(libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev)
test_packages=(chromium)

setup() {
  command -v cargo >/dev/null || { echo "x: cargo not found: install the Rust toolchain (rustup) first" >&2; exit 1; }
  local missing=()
  for p in "${debian_packages[@]}" "$@"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "x: installing ${missing[*]} with apt-get" >&2
    local sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}"
  fi
}

# The Python package: a virtual environment in target/pyenv with maturin, numpy, pytest (and
# rosbags, for the tests) from PyPI, then `pip install ./python`, the wheel maturin builds, as a user gets it. $1 is its Cargo
# profile: `release` (what a user's `pip install ./python` builds) for the benchmarks; `dev` for
# the tests, whose settings are the test profile's (Cargo.toml), so the wheel reuses every crate
# `cargo test --workspace` compiled (python/Cargo.toml asks for the same dependency features)
# instead of compiling the tree again in release: about 1 min of CI instead of 7. (Not `test`:
# cargo builds a library in the test profile as a test harness, which Python cannot load.) The
# pytest run then checks it against the CLI that `cargo test` built (target/debug/primgrasp).
python_env() {
  local profile="${1:-release}"
  command -v python3 >/dev/null || { echo "x: python3 not found: the Python package needs CPython >= 3.9" >&2; exit 1; }
  local venv=target/pyenv
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "maturin>=1.9,<2" "numpy>=1.21" "pytest>=7" \
    "rosbags>=0.10; python_version >= '3.10'"  # a third party's ROS 1 bag reader and writer, for the tests
  PATH="$PWD/$venv/bin:$PATH" MATURIN_PEP517_ARGS="--profile $profile" \
    "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation ./python
}

python_tests() {
  local venv=target/pyenv
  python_env dev
  cargo test -q --no-run --workspace 2>/dev/null  # the CLI at target/debug/primgrasp, as cargo test builds it
  PRIMGRASP_BIN="$PWD/target/debug/primgrasp" "$venv/bin/python" -m pytest -q python/tests "$@"
}

# Seeds for the fuzzers' corpora, from the project's own files (fuzz/corpus is not committed).
fuzz_seeds() {
  local c=fuzz/corpus
  mkdir -p $c/{pcd,ply,scene_toml,mesh,urdf,robot_toml,pick_scene,plan_json,intent_inputs,mcap,pointcloud2,bag,db3}
  cp scenes/*.toml $c/scene_toml/
  cp scenes/pick/*.toml $c/pick_scene/
  cp robots/mico/robot.toml $c/robot_toml/
  cp robots/mico/mico.urdf $c/urdf/
  cp robots/mico/hulls/finger_distal.obj $c/mesh/
  printf 'VERSION .7\nFIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F U U\nCOUNT 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n0.1 0.2 1.0 4278190335 1\nnan nan nan 0 0\n' > $c/pcd/ascii.pcd
  # A binary_compressed seed (as every real scan is): 64 points, field-major, LZF literal runs and
  # one back reference (the constant colour column), so the fuzzer starts inside the decoder.
  python3 - "$c/pcd/compressed.pcd" <<'PY'
import struct, sys
n = 64
raw = b"".join(struct.pack("<f", 0.01 * i) for i in range(n))
raw += b"".join(struct.pack("<f", -0.02 * i) for i in range(n))
raw += b"".join(struct.pack("<f", 1.0 + 0.001 * i) for i in range(n))
rgb = struct.pack("<I", 0xFF336699) * n
lab = b"".join(struct.pack("<I", i % 3) for i in range(n))
lit = lambda b: b"".join(bytes([len(b[k:k + 32]) - 1]) + b[k:k + 32] for k in range(0, len(b), 32))
# rgb: its first value, then a back reference 4 bytes back for the other 252 bytes, in
# references of at most 264 bytes (length byte 252 - 2 - 7 = 243, offset 3).
packed = lit(raw) + lit(rgb[:4]) + bytes([7 << 5, 252 - 9, 3]) + lit(lab)
data = raw + rgb + lab
hdr = (f"VERSION .7\nFIELDS x y z rgb label\nSIZE 4 4 4 4 4\nTYPE F F F U U\nCOUNT 1 1 1 1 1\n"
       f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary_compressed\n").encode()
open(sys.argv[1], "wb").write(hdr + struct.pack("<II", len(packed), len(data)) + packed)
PY
  printf 'ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 1 255\n0.1 0 1 0\n3 0 1 1\n' > $c/ply/ascii.ply
  local plan=target/tmp/fuzz-plan.json
  if [ ! -s "$c/plan_json/plan.json" ]; then
    mkdir -p target/tmp
    cargo run --release -q -p primgrasp -- pick scenes/pick/sphere.toml --out "$plan" --quiet >/dev/null
    # A real plan cut to 6 points (indices and gripper times kept consistent): a 400 kB seed
    # would make every execution parse 400 kB.
    python3 - "$plan" "$c/plan_json/plan.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
p["points"] = p["points"][:6]
p["pregrasp_index"], p["grasp_index"], p["lift_index"] = 2, 3, 5
for g in p.get("gripper", []):
    g["time_from_start"] = min(g["time_from_start"], p["points"][3]["time_from_start"])
json.dump(p, open(sys.argv[2], "w"))
PY
  fi
  if [ ! -s "$c/mcap/ros2.mcap" ]; then
    # Small recordings of the PCD seed above (twice), ROS 2 and ROS 1, and its bare messages.
    local rec="cargo run --release -q -p primgrasp-cloud --example record --"
    $rec $c/mcap/ros2.mcap $c/pcd/ascii.pcd $c/pcd/ascii.pcd 2>/dev/null
    $rec $c/mcap/ros1.mcap --ros1 $c/pcd/ascii.pcd 2>/dev/null
    $rec $c/pointcloud2/cdr.msg $c/pcd/ascii.pcd 2>/dev/null
    $rec $c/pointcloud2/ros1.msg --ros1 $c/pcd/ascii.pcd 2>/dev/null
  fi
  if [ ! -s "$c/bag/stored.bag" ]; then
    # ROS 1 bags of the same two clouds: a stored chunk, a bz2 one and an lz4 one; one with /tf_static.
    local rec="cargo run --release -q -p primgrasp-cloud --example record --"
    $rec $c/bag/stored.bag $c/pcd/ascii.pcd $c/pcd/ascii.pcd 2>/dev/null
    $rec $c/bag/bz2.bag --bz2 $c/pcd/ascii.pcd $c/pcd/ascii.pcd 2>/dev/null
    $rec $c/bag/lz4.bag --lz4 $c/pcd/ascii.pcd $c/pcd/ascii.pcd 2>/dev/null
    $rec $c/bag/tf.bag --tf 0.1,0,0.7,0,0.7071068,0,0.7071068 $c/pcd/ascii.pcd 2>/dev/null
  fi
  if [ ! -s "$c/db3/two.db3" ]; then
    # A ROS 2 bag's SQLite storage with the same two clouds.
    cargo run --release -q -p primgrasp-cloud --example record -- $c/db3/two.db3 $c/pcd/ascii.pcd $c/pcd/ascii.pcd 2>/dev/null
  fi
  if [ ! -s "$c/db3/two.db3.zstd" ]; then
    # The same compressed whole (ros2 bag record --compression-mode file).
    cargo run --release -q -p primgrasp-cloud --example record -- $c/db3/two.db3.zstd $c/pcd/ascii.pcd $c/pcd/ascii.pcd 2>/dev/null
  fi
  if [ ! -s "$c/intent_inputs/detect.json" ]; then
    cargo run --release -q -p primgrasp -- detect "$(synth_default)" --json --quiet > $c/intent_inputs/detect.json
    printf 't,x,y,z,qx,qy,qz,qw\n0,0.2,0,0.4,0,0,0,1\n0.1,0.25,0.01,0.38,0,0,0.0998,0.995\n' > $c/intent_inputs/poses.csv
  fi
}

synth_default() {
  local pcd=target/tmp/fuzz-default.pcd
  cargo run --release -q -p primgrasp -- synth --builtin default --out "$pcd" --quiet >/dev/null
  echo "$pcd"
}

# Runs each target (all by default) until FUZZ_RUNS executions (10 million) or FUZZ_SECONDS
# (3600), then prints one table row per target from libFuzzer's last status line. A crash stops
# that target (its input is in fuzz/artifacts/TARGET/) and makes the command exit 1.
fuzz() {
  command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
  local runs="${FUZZ_RUNS:-10000000}" secs="${FUZZ_SECONDS:-3600}" failed=0
  local targets=("$@")
  [ ${#targets[@]} -gt 0 ] || targets=(pcd ply scene_toml mesh pick_scene intent_inputs plan_json robot_toml urdf mcap pointcloud2 bag db3)
  fuzz_seeds
  mkdir -p target/tmp
  local table=target/tmp/fuzz-table.md
  echo "| target | executions | seconds | executions/s | crashes |" > "$table"
  echo "|---|---:|---:|---:|---:|" >> "$table"
  for t in "${targets[@]}"; do
    local log=target/tmp/fuzz-$t.log rc=0
    echo "x fuzz: $t (log: $log)" >&2
    # mcap: the mcap crate allocates what a record claims (up to 4 GB for a string) before
    # reading it; Linux never backs the untouched pages, so only libFuzzer's 2 GB malloc limit
    # trips on it (crates/cloud/tests/fuzz_regressions.rs). Look past it to what follows.
    local extra=() maxlen=16384
    [ "$t" = mcap ] && extra=(-malloc_limit_mb=8192)
    # db3: a SQLite database is whole pages (4 KB); the smallest rosbag2 one is six of them.
    [ "$t" = db3 ] && maxlen=32768
    RUSTC_BOOTSTRAP=1 cargo fuzz run -O "$t" -- -runs="$runs" -max_total_time="$secs" \
      -max_len="$maxlen" -print_final_stats=1 "${extra[@]}" > "$log" 2>&1 || rc=$?
    local done_line execs s
    done_line=$(grep -E '^Done [0-9]+ runs in [0-9]+ second' "$log" | tail -1 || true)
    execs=$(grep -E '^stat::number_of_executed_units:' "$log" | tail -1 | awk '{print $2}')
    s=$(echo "$done_line" | awk '{print $5}')
    [ -n "$s" ] || s=$(grep -oE 'time: *[0-9]+' "$log" | tail -1 | grep -oE '[0-9]+' || echo "?")
    local crashes=0
    if [ $rc -ne 0 ]; then crashes=1; failed=1; echo "x fuzz: $t crashed: see $log and fuzz/artifacts/$t/" >&2; fi
    local rate="?"
    [ -n "$execs" ] && [ "$s" != "?" ] && [ "$s" -gt 0 ] && rate=$((execs / s))
    echo "| \`$t\` | ${execs:-?} | $s | $rate | $crashes |" | tee -a "$table"
  done
  echo "x fuzz: table in $table" >&2
  return $failed
}

cmd="${1:-}"; [ $# -gt 0 ] && shift
case "$cmd" in
  demo)  setup; cargo run --release -q -p primgrasp -- pick scenes/pick/three_primitives.toml --out plan.json --viz plan.png --html plan.html "$@" ;;
  test)  setup "${test_packages[@]}"
         skips=target/tmp/skipped-tests.txt; mkdir -p target/tmp; rm -f "$skips"
         cargo test --workspace "$@"
         python_tests -rs
         # The last line: how many Rust checks skipped and why (pytest's own summary, above,
         # lists its skips with -rs). Under CI=true a missing ../shared or Chromium fails instead.
         if [ -s "$skips" ]; then
           echo "x test: $(wc -l < "$skips") Rust checks skipped: $(sort "$skips" | uniq -c | sed 's/^ *//' | paste -sd ';' -)"
         else
           echo "x test: 0 Rust checks skipped"
         fi ;;
  python) setup; python_tests "$@" ;;
  bench) setup
         cargo run --release -q -p primgrasp -- bench segment "$@"
         cargo run --release -q -p primgrasp -- bench detect "$@"
         cargo run --release -q -p primgrasp -- bench ik
         cargo run --release -q -p primgrasp -- bench pick
         cargo run --release -q -p primgrasp -- bench render
         python_env
         target/pyenv/bin/python python/bench/detect.py ;;
  pictures) setup
         cargo build --release -q -p primgrasp
         pg=target/release/primgrasp
         mkdir -p docs/img docs/img/real
         $pg render scenes/pick/three_primitives.toml --viz docs/img/pick_three_primitives.png --viz-size 960x540
         $pg render scenes/four_objects.toml --viz docs/img/detect_four_objects.png --viz-size 960x540 --seed 1
         # Clutter before and after the concave split (the same scan, detected both ways).
         mkdir -p target/tmp
         $pg synth scenes/clutter/eight_objects.toml --out target/tmp/eight.pcd --quiet >/dev/null
         $pg detect target/tmp/eight.pcd --no-split-concave --viz docs/img/clutter_before.png --viz-size 960x540 --quiet >/dev/null
         $pg detect target/tmp/eight.pcd --viz docs/img/clutter_after.png --viz-size 960x540 --quiet >/dev/null
         # Objects seen in two pieces, before and after the join.
         $pg synth scenes/clutter/seen_in_two_pieces.toml --out target/tmp/two.pcd --quiet >/dev/null
         $pg detect target/tmp/two.pcd --no-join-parts --viz docs/img/two_pieces_before.png --viz-size 960x540 --quiet >/dev/null
         $pg detect target/tmp/two.pcd --viz docs/img/two_pieces_after.png --viz-size 960x540 --quiet >/dev/null
         # Objects lying diagonally behind others, along rows and columns only, then along the parts.
         $pg synth scenes/clutter/lying_diagonally_behind.toml --out target/tmp/diagonal.pcd --quiet >/dev/null
         $pg detect target/tmp/diagonal.pcd --no-join-along --viz docs/img/diagonal_before.png --viz-size 960x540 --quiet >/dev/null
         $pg detect target/tmp/diagonal.pcd --viz docs/img/diagonal_after.png --viz-size 960x540 --quiet >/dev/null
         shared="${PRIMGRASP_SHARED:-../shared}/data/clouds"
         if [ -f "$shared/learn33.pcd" ]; then
           # Real scans are not ours to commit: docs/img/real is ignored by git.
           $pg detect "$shared/learn33.pcd" --viz docs/img/real/mosd_learn33_detect.png --viz-size 960x540 --quiet >/dev/null
           $pg detect "$shared/test55.pcd" --viz docs/img/real/mosd_test55_detect.png --viz-size 960x540 --quiet >/dev/null
           echo "wrote docs/img/real/mosd_learn33_detect.png, docs/img/real/mosd_test55_detect.png"
         else
           echo "x: $shared not found: the real mOSD pictures are not made" >&2
         fi ;;
  bench-clutter) setup
         # #15's ratio on one real scene: mOSD's test55 (14 labelled objects) with only its 3 and
         # its 10 largest objects kept (the others' points made missing), timed beside the whole
         # scan, on one thread and on every core.
         shared="${PRIMGRASP_SHARED:-../shared}/data/clouds"
         [ -f "$shared/test55.pcd" ] || { echo "x bench-clutter: $shared/test55.pcd not found" >&2; exit 1; }
         cargo build --release -q -p primgrasp -p primgrasp-cloud --example keep_objects
         mkdir -p target/tmp
         for k in 3 10; do
           target/release/examples/keep_objects "$shared/test55.pcd" $k target/tmp/test55_keep$k.pcd
         done
         for t in 1 0; do
           target/release/primgrasp bench detect --threads $t "$@" target/tmp/test55_keep3.pcd \
             target/tmp/test55_keep10.pcd "$shared/test55.pcd"
         done ;;
  soak)  setup; cargo run --release -q -p primgrasp -- eval soak --scenes 1000 "$@" ;;
  fuzz)  setup; fuzz "$@" ;;
  setup) setup "${test_packages[@]}" ;;
  *) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
