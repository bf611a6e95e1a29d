#!/usr/bin/env bash
# Every test of compliant_pivot, from a fresh clone: installs what it needs
# (Rust crates through cargo, the Python venv with the ROS 2 wheels and our
# interfaces), then runs
#   0. the ament package install (scripts/install_package.sh: lib/compliant_pivot,
#      share/compliant_pivot, the ament index marker, in the venv),
#   1. cargo fmt --check and cargo clippy -D warnings,
#   2. cargo test: the math (Jacobians, EKF properties, closed loop, frames,
#      parameters, bad input) and the message layouts,
#   3. pytest tests/python: interfaces, the mock's physics, the node through
#      real DDS against rclpy peers, and short closed-loop experiments,
#   4. the ROS 2 Jazzy venv (.venv-jazzy) and tests/python/test_distro_interop.py with it,
#   5. the outside contract probe, when CONTRACT_PROBE names it (its path).
# Usage: scripts/test.sh [--quick]   (--quick: skip clippy and the experiments)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
QUICK=0
[[ "${1:-}" == "--quick" ]] && QUICK=1

step() { printf '\n==> %s\n' "$*"; }

command -v cargo >/dev/null || { echo "error: cargo not found: install the Rust toolchain (rustup) first" >&2; exit 2; }

step "Python venv with the ROS 2 wheels and compliant_pivot_msgs"
# Kilted, whatever ROS_DISTRO a sourced ROS setup left in the environment.
scripts/setup_venv.sh --distro kilted
PY="$ROOT/.venv/bin/python"

step "Build (debug): library, node, examples"
cargo build --workspace --all-targets --locked

step "Install the package into the venv's ament prefix (ros2 run's layout)"
scripts/install_package.sh

step "Format and lints"
cargo fmt --all -- --check
if [[ $QUICK == 0 ]]; then
  cargo clippy --workspace --all-targets --locked -- -D warnings
  # The benchmark's instrumented builds (examples/load_gen/ --count-alloc, --phases).
  cargo clippy -p compliant_pivot --all-targets --locked --features count-alloc,sample-phases -- -D warnings
fi

step "The other distros' builds compile (Jazzy, Lyrical)"
cargo check --locked --no-default-features --features jazzy
cargo check --locked --no-default-features --features lyrical

step "Rust tests"
cargo test --workspace --locked
# The phase probes as the benchmark builds them (they compile to nothing without the feature).
cargo test -p compliant_pivot --lib --locked --features sample-phases sample_phases

step "Python tests (mock, node over DDS, experiments)"
PYTEST_ARGS=(-q -p no:cacheprovider)
[[ $QUICK == 1 ]] && PYTEST_ARGS+=(-m "not slow")
"$PY" -m pytest "${PYTEST_ARGS[@]}" tests/python

step "ROS 2 Jazzy: .venv-jazzy (Jazzy wheels, our interfaces) and the interop test with its rclpy"
# About 2 min from scratch on 2 cores, 1 s when up to date; the normal run above
# ran the same test with Kilted's rclpy (.venv).
VENV="$ROOT/.venv-jazzy" scripts/setup_venv.sh --distro jazzy
"$ROOT/.venv-jazzy/bin/python" -m pytest "${PYTEST_ARGS[@]}" tests/python/test_distro_interop.py

PROBE="${CONTRACT_PROBE:-}"
if [[ -n "$PROBE" && -f "$PROBE" ]]; then
  step "Contract probe"
  "$PY" "$PROBE" target/debug/compliant_pivot config/default.yaml
else
  echo "(the outside contract probe: skipped; CONTRACT_PROBE=path/to/contract_probe.py runs it)"
fi

step "All tests passed"
