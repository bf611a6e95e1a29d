#!/usr/bin/env bash
# One pass of the latency benchmark (docs/speed.md, issue "Latency you can
# prove"), every run docs/speed.md's tables come from, in one go: builds the
# release binaries (the plain node and relay, the count-alloc node, the
# sample-phases node and relay), then runs load_gen at 1, 2 and 4 kHz and
# with two arms, the start-up, the allocations and the phases, the rclpy
# peer (scripts/bench_latency.py, when the venv is there), then the
# library cycle (criterion, and callgrind's instruction count when valgrind
# is there). Each run's standard output goes to OUT under a heading.
#
# The round-trip runs drive node and relay side by side in turn (load_gen's
# default, slices of 2.5 s); the A/A runs (--calibrate: the relay in both
# places) give the benchmark's own resolution at 1 kHz and with two arms.
#
# Usage: scripts/speed_pass.sh OUT.md [ROUNDS]   (ROUNDS: pairs of slices, 24 by default)
# Write OUT where git ignores it, e.g. results/speed-pass.md (results/ is
# gitignored): the figures go into docs/speed.md's tables, not the output.
# Run it on a quiet machine: it takes about 20 minutes on two cores, and
# anything else running moves the tails. Not part of scripts/test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:?usage: scripts/speed_pass.sh OUT.md [ROUNDS]}
ROUNDS=${2:-24}
R=target/release
LG=$R/examples/load_gen

echo "==> building (release)"
cargo build --release --locked --features count-alloc --bin compliant_pivot
cp $R/compliant_pivot $R/compliant_pivot-count-alloc
cargo build --release --locked --features sample-phases --bin compliant_pivot --example relay
cp $R/compliant_pivot $R/compliant_pivot-phases
cp $R/examples/relay $R/examples/relay-phases
cargo build --release --locked --bin compliant_pivot --example relay --example load_gen
cargo build --release --locked -p compliant_pivot_core --example cycle_count

{
  echo "## Pass of $(date -u '+%Y-%m-%d %H:%M') UTC, commit $(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . || echo ' (with uncommitted changes)')"
  echo
  echo "scripts/speed_pass.sh, $ROUNDS rounds; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)."
  echo
} >"$OUT"

run() {
  local name=$1
  shift
  echo "==> $name: $*"
  { echo "#### $name"; echo; echo "    $*"; echo; "$@" 2>/dev/null; echo; } >>"$OUT"
}

run rate1000 $LG --rate 1000 --rounds "$ROUNDS"
run rate2000 $LG --rate 2000 --rounds "$ROUNDS"
run rate4000 $LG --rate 4000 --rounds "$ROUNDS"
run two_arms $LG --two-arms --rounds "$ROUNDS"
run calibrate1000 $LG --calibrate --rate 1000 --rounds "$ROUNDS"
run calibrate_two_arms $LG --calibrate --two-arms --rounds "$ROUNDS"
run startup $LG --startup 5
run count-alloc $LG --count-alloc --rounds 2
run phases1000 $LG --phases --rate 1000 --rounds 8
run phases4000 $LG --phases --rate 4000 --rounds 8
if [ -x .venv/bin/python ]; then
  run python_peer .venv/bin/python scripts/bench_latency.py --seconds 10 --repeat 4 --no-build
fi
run cycle cargo bench --locked -p compliant_pivot_core --bench cycle -- --warm-up-time 3 --measurement-time 8
if command -v valgrind >/dev/null; then
  for cfg in defaults paper; do
    f=$(mktemp)
    valgrind --tool=callgrind --callgrind-out-file="$f" $R/examples/cycle_count "$cfg" 20000 >/dev/null 2>&1
    {
      echo "#### instructions per cycle, $cfg (callgrind, 20000 cycles)"
      echo
      callgrind_annotate --inclusive=yes "$f" 2>/dev/null |
        awk '/Engine::step /{gsub(",", "", $1); printf "    Engine::step inclusive: %d instructions, %.0f per cycle\n", $1, $1 / 20000; exit}'
      echo
    } >>"$OUT"
    rm -f "$f"
  done
fi
echo "load average at end: $(cut -d' ' -f1-3 /proc/loadavg)." >>"$OUT"
echo "==> written: $OUT"
