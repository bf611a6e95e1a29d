#!/usr/bin/env bash
# The first command to run: sets everything up on a fresh machine, then runs
# the paper's experiments (Almeida & Karayiannidis, IROS 2017, section VI):
# the node's own core against the mock PR2's physics, headless in simulated
# time (src/headless: one process a run, the runs on every core), and prints
# the results table beside the paper's figures, with a progress line.
#
#   scripts/demo.sh                         # full protocol: 6 experiments x 20 runs x 15 s (~35 s on 2 cores)
#   scripts/demo.sh --dds                   # the same with the real node over DDS against the rclpy mock (~50 min)
#   scripts/demo.sh --experiments regulation_default,pivoting_default --runs 2
#
# Steps: scripts/setup_venv.sh (Python 3.11 venv with the ROS 2 wheels and the
# project's interfaces; ~1 s when done), cargo build --release (the node and
# the headless runner), scripts/run_experiments.py with every argument passed
# through (see its --help: --runs, --duration, --experiments, --out,
# --profile, --seed, --jobs, --dds, ...), then scripts/plot_experiments.py
# (PNG plots into <out>/plots).
# Results: results/results.md (table, seeds, machine, per-run rows),
# results/<experiment>/run_<k>.csv (time series), results/plots/*.png.
#
# With --dds, DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a
# private ROS_DOMAIN_ID (random unless ROS_DOMAIN_ID is set), so other users
# and parallel runs do not cross.  Ctrl-C stops the runner, which stops the
# node and the mock (they also get SIGTERM if the runner dies).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$(pwd)

case "${1:-}" in
  -h|--help)
    sed -n '2,24p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
    exit 0 ;;
esac

step() { printf '\n==> %s\n' "$*"; }

command -v cargo >/dev/null || { echo "demo.sh: cargo not found: install the Rust toolchain (https://rustup.rs) first" >&2; exit 2; }

# Where the results go (to find them for the plots): the runner's --out.
OUT="$ROOT/results"
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  case "${args[$i]}" in
    --out) OUT="${args[$((i + 1))]:-$OUT}" ;;
    --out=*) OUT="${args[$i]#--out=}" ;;
  esac
done

step "Python venv with the ROS 2 wheels and compliant_pivot_msgs (scripts/setup_venv.sh)"
scripts/setup_venv.sh
PY="$ROOT/.venv/bin/python"

step "Build the node and install the package into the venv (scripts/install_package.sh --release)"
scripts/install_package.sh --release

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [[ -z "${ROS_DOMAIN_ID:-}" ]]; then
  ROS_DOMAIN_ID=$((100 + RANDOM % 100))
fi
export ROS_DOMAIN_ID

RUNNER_PID=""
cleanup() {
  local status=$?
  if [[ -n "$RUNNER_PID" ]] && kill -0 "$RUNNER_PID" 2>/dev/null; then
    # The runner stops the node and the mock on SIGTERM (and SIGINT).
    kill -TERM "$RUNNER_PID" 2>/dev/null || true
    for _ in $(seq 1 150); do
      kill -0 "$RUNNER_PID" 2>/dev/null || break
      sleep 0.1
    done
    kill -KILL "$RUNNER_PID" 2>/dev/null || true
  fi
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

step "Experiments (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery on localhost): scripts/run_experiments.py $*"
set +e
"$PY" scripts/run_experiments.py "$@" &
RUNNER_PID=$!
wait "$RUNNER_PID"
STATUS=$?
RUNNER_PID=""
set -e
if [[ $STATUS -ge 2 ]]; then
  echo "demo.sh: the experiments did not complete (exit status $STATUS)" >&2
  exit "$STATUS"
fi

step "Plots (scripts/plot_experiments.py)"
"$PY" scripts/plot_experiments.py --results "$OUT"

if [[ $STATUS -ne 0 ]]; then
  echo "demo.sh: some runs failed: see $OUT/results.md" >&2
fi
exit "$STATUS"
