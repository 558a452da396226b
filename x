#!/usr/bin/env bash
# primgrasp's entry point. On a fresh Debian machine with only the Rust toolchain:
#   ./x demo     build, then run the main job: a pick on the default scene (scenes/pick/three_primitives.toml)
#   ./x test     build, then run the whole test suite (what CI runs): the Rust tests, then the
#                Python package built into a virtual environment (target/pyenv) and its pytest
#   ./x bench    the benchmark tables of the README (prints medians; takes a few minutes)
#   ./x pictures the README's pictures (docs/img; the real-scan ones only with ../shared)
#   ./x soak     1000 random pick scenes, every plan through the independent validator (~4 min)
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

# The Python package: a virtual environment in target/pyenv with maturin, numpy and pytest from
# PyPI, then `pip install ./python`, the wheel maturin builds, as a user gets it. $1 is its Cargo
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
  "$venv/bin/python" -m pip install -q --disable-pip-version-check "maturin>=1.9,<2" "numpy>=1.21" "pytest>=7"
  PATH="$PWD/$venv/bin:$PATH" MATURIN_PEP517_ARGS="--profile $profile" \
    "$venv/bin/python" -m pip install -q --disable-pip-version-check --no-build-isolation ./python
}

python_tests() {
  local venv=target/pyenv
  python_env dev
  cargo test -q --no-run --workspace 2>/dev/null  # the CLI at target/debug/primgrasp, as cargo test builds it
  PRIMGRASP_BIN="$PWD/target/debug/primgrasp" "$venv/bin/python" -m pytest -q python/tests "$@"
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
         shared="${PRIMGRASP_SHARED:-../shared}/data/clouds"
         if [ -f "$shared/learn33.pcd" ]; then
           # Real scans are not ours to commit: docs/img/real is ignored by git.
           $pg detect "$shared/learn33.pcd" --viz docs/img/real/mosd_learn33_detect.png --viz-size 960x540 --quiet >/dev/null
           $pg detect "$shared/test55.pcd" --viz docs/img/real/mosd_test55_detect.png --viz-size 960x540 --quiet >/dev/null
           echo "wrote docs/img/real/mosd_learn33_detect.png, docs/img/real/mosd_test55_detect.png"
         else
           echo "x: $shared not found: the real mOSD pictures are not made" >&2
         fi ;;
  soak)  setup; cargo run --release -q -p primgrasp -- eval soak --scenes 1000 "$@" ;;
  setup) setup "${test_packages[@]}" ;;
  *) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
