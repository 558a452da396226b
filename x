#!/usr/bin/env bash
# primgrasp's entry point. On a fresh Debian machine with only the Rust toolchain:
#   ./x demo     build, then run the main job: a pick on the default scene (scenes/pick/three_primitives.toml)
#   ./x test     build, then run the whole test suite (what CI runs)
#   ./x bench    the benchmark tables of the README (prints medians; takes a few minutes)
# Each installs the system packages it needs first (Debian, via apt-get): OMPL 1.5 and the
# Boost libraries it links.
set -euo pipefail
cd "$(dirname "$0")"

debian_packages=(libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev)

setup() {
  command -v cargo >/dev/null || { echo "x: cargo not found: install the Rust toolchain (rustup) first" >&2; exit 1; }
  local missing=()
  for p in "${debian_packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "x: installing ${missing[*]} with apt-get" >&2
    local sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}"
  fi
}

cmd="${1:-}"; [ $# -gt 0 ] && shift
case "$cmd" in
  demo)  setup; cargo run --release -q -p primgrasp -- pick scenes/pick/three_primitives.toml --out plan.json "$@" ;;
  test)  setup; cargo test --workspace "$@" ;;
  bench) setup
         cargo run --release -q -p primgrasp -- bench segment "$@"
         cargo run --release -q -p primgrasp -- bench detect "$@"
         cargo run --release -q -p primgrasp -- bench ik
         cargo run --release -q -p primgrasp -- bench pick ;;
  setup) setup ;;
  *) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
