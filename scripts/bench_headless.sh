#!/usr/bin/env bash
# Headless speed (a benchmark, not a test): simulated seconds per wall
# second for one run and for the paper's protocol, on one job and on every
# core; the robustness table's wall time; and one lock-step run over DDS
# beside them. Prints the figures docs/headless.md quotes.
#   scripts/bench_headless.sh [--no-dds]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
cargo build --release --locked --bins -q
J=$(nproc)
# Wall seconds of a runner; exit status 1 (a run failed, a row missed its
# targets) still times the run, 2 or more is an error.
wall() {
  local t0 rc=0
  t0=$(date +%s.%N)
  "$@" > "$OUT/log" 2>&1 || rc=$?
  if ((rc >= 2)); then tail -20 "$OUT/log" >&2; return 1; fi
  echo "$(date +%s.%N) - $t0" | bc
}
sim_of() { "$PY" - "$1" <<'PYEOF'
import json, sys, pathlib
recs = [json.loads(p.read_text()) for p in pathlib.Path(sys.argv[1]).rglob("run_*.json")]
print(f"{sum((r.get('mock') or {}).get('sim_time', 0.0) for r in recs):.1f} {len(recs)}")
PYEOF
}
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
t=$(wall "$PY" scripts/run_experiments.py --runs 1 --duration 15 --experiments regulation_default --jobs 1 --out "$OUT/one")
read -r s n <<< "$(sim_of "$OUT/one")"
own=$("$PY" -c "import json,glob; print(json.load(open(glob.glob('$OUT/one/*/run_0.json')[0]))['wall_time'])")
printf 'one run (regulation, 15 s after the approach): %.1f s of sim in %.2f s of wall (%.2f s of it the headless process: %.0fx real time)\n' "$s" "$t" "$own" "$(echo "$s / $own" | bc -l)"
for jobs in 1 "$J"; do
  t=$(wall "$PY" scripts/run_experiments.py --runs 20 --duration 15 --jobs "$jobs" --out "$OUT/p$jobs")
  read -r s n <<< "$(sim_of "$OUT/p$jobs")"
  printf 'the protocol (%d runs of 15 s), %d job(s): %.0f s of sim in %.1f s of wall: %.0fx real time\n' "$n" "$jobs" "$s" "$t" "$(echo "$s / $t" | bc -l)"
done
t=$(wall "$PY" scripts/run_robustness.py --runs 5 --duration 30 --out "$OUT/rob")
read -r s n <<< "$(sim_of "$OUT/rob")"
printf 'the robustness table (%d goals of 30 s), %d jobs: %.0f s of sim in %.1f s of wall: %.0fx real time\n' "$n" "$J" "$s" "$t" "$(echo "$s / $t" | bc -l)"
if [[ "${1:-}" != "--no-dds" ]]; then
  t=$(wall "$PY" scripts/run_experiments.py --dds --runs 1 --duration 15 --experiments regulation_default --out "$OUT/dds")
  "$PY" - "$OUT/dds" "$t" <<'PYEOF'
import json, sys, pathlib
r = json.loads(next(pathlib.Path(sys.argv[1]).rglob("run_*.json")).read_text())
m = r.get("mock") or {}
print(f"one run over DDS, lock-step (the real node, the rclpy mock): {m.get('sim_time', 0):.1f} s of sim in "
      f"{m.get('elapsed', 0):.1f} s of the mock's wall time ({m.get('realtime_factor', 0):.2f}x real time); "
      f"{float(sys.argv[2]):.1f} s with start-up")
PYEOF
fi
