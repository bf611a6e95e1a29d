#!/usr/bin/env bash
# Mutation testing of the math (issue "Tests that pin every equation"):
# cargo-mutants over compliant_pivot_core (model, EKF, estimator, controller,
# measurement forming, safety, the mode machine, parameter validation), run in
# shards so a slice fits a session on two cores, and a summary per file.
#
# Usage: scripts/mutants.sh [--shard K/N] [--out DIR] [--list] [--groups] [--group NAME]... [-- extra cargo-mutants args]
#   --shard K/N   run only shard K of N (0-based), e.g. 0/8; default: all
#   --out DIR     write the results under DIR/mutants.out (default: ./mutants.out)
#   --list        list the mutants and exit
#   --groups      every file of the crate, one group after the other, each with
#                 only the tests that reach it (far fewer test binaries to build
#                 per mutant; a narrower selection can only turn a caught mutant
#                 into a missed one): results under DIR/<group>/mutants.out;
#                 the args after -- are then cargo-mutants options only (--in-place)
#   --group NAME  as --groups, only the named group (repeatable): model, ekf,
#                 estimator, controller, forming, health, engine, params,
#                 calibrate
# Results: mutants.out/ (cargo-mutants' own), and the summary on stdout, which
# tells the missed mutants documented as equivalent (scripts/mutants_equivalents.txt)
# from the others; exit status 0 when there are no others.
# Not part of scripts/test.sh: the whole set takes hours on two cores.
# On a shared machine: nice -n 10 scripts/mutants.sh -- --jobs 1 --file core/src/X.rs
# (--re REGEX selects mutants by name; --in-place, in a scratch git worktree
# of one's own, reuses its target/ instead of building a copy from scratch).
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=27.1.0
if ! cargo mutants --version 2>/dev/null | grep -q "$VERSION"; then
  echo "==> installing cargo-mutants $VERSION (once)"
  cargo install --locked cargo-mutants --version "$VERSION"
fi
# No debug info in the mutants' builds: each mutant relinks every test binary,
# and without debug info that costs about a tenth of the CPU (measured here:
# 2.4 s against 28 s of user time per rebuild); what the tests catch is the same.
export CARGO_PROFILE_DEV_DEBUG="${CARGO_PROFILE_DEV_DEBUG:-0}"
ARGS=(--package compliant_pivot_core --timeout-multiplier 3 --no-shuffle)
OUT=.
GROUPS_MODE=0
ONLY=()
EXTRA=()
LIST=0
# group | files | the tests that reach them (cargo test arguments)
GROUP_TABLE=(
  "model|core/src/model.rs|--lib --test jacobians --test properties --test ekf_exact --test controller_exact --test closed_loop --test bad_input"
  "ekf|core/src/ekf.rs core/src/mat4.rs core/src/consider.rs|--lib --test ekf_exact --test bad_input --test properties --test estimator_exact --test jacobians --test closed_loop"
  "estimator|core/src/estimator.rs core/src/filter.rs|--lib --test estimator_exact --test engine_api --test tare --test gaps --test health --test closed_loop"
  "controller|core/src/controller.rs core/src/modes.rs|--lib --test controller_exact --test closed_loop --test engine_api --test tare --test properties"
  "forming|core/src/measurement.rs core/src/safety.rs|--lib --test forming_exact --test frames --test safety --test bad_input --test engine_api --test tare --test closed_loop"
  "health|core/src/health/mod.rs|--lib --test health --test engine_api --test tare --test closed_loop"
  "engine|core/src/engine/mod.rs core/src/engine/checks.rs core/src/engine/control.rs core/src/engine/goals.rs core/src/engine/step.rs core/src/engine/tare.rs core/src/engine/view.rs core/src/report.rs core/src/status.rs core/src/types.rs|--lib --test alloc --test bad_input --test closed_loop --test engine_api --test tare --test gaps --test health --test properties --test safety"
  "params|core/src/params/mod.rs core/src/params/declare.rs core/src/params/map.rs core/src/params/setting.rs core/src/params/validate.rs core/src/params/value.rs core/src/params/vocab.rs|--lib --test bad_input --test health"
  "calibrate|core/src/calibrate/mod.rs core/src/calibrate/gravity.rs core/src/calibrate/machine.rs core/src/calibrate/machine/approach.rs core/src/calibrate/machine/excite/mod.rs core/src/calibrate/machine/finish.rs core/src/calibrate/machine/free_space.rs core/src/calibrate/machine/release.rs core/src/calibrate/grasp/mod.rs core/src/calibrate/grasp/tests.rs core/src/engine/calibration.rs|--lib --test calibrate"
)
while [[ $# -gt 0 ]]; do
  case "$1" in
    --groups) GROUPS_MODE=1; shift ;;
    --group) GROUPS_MODE=1; ONLY+=("$2"); shift 2 ;;
    --shard) ARGS+=(--shard "$2"); shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    --list) LIST=1; shift ;;
    --) shift; EXTRA=("$@"); break ;;
    *) echo "mutants.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
if [[ $LIST == 1 ]]; then
  exec cargo mutants "${ARGS[@]}" --list "${EXTRA[@]}"
fi
# cargo-mutants exits 2 when mutants are missed: report, do not stop here.
set +e
# The exit status: cargo-mutants' own failure if it failed otherwise (1:
# usage, 3: timeouts, 4: the unmutated tree fails); else the summary's
# (0: nothing missed outside scripts/mutants_equivalents.txt, 1: some).
verdict() {
  local summary=$?
  if [[ $rc -ne 0 && $rc -ne 2 ]]; then exit "$rc"; fi
  exit "$summary"
}
if [[ $GROUPS_MODE == 1 ]]; then
  rc=0
  dirs=()
  for g in "${GROUP_TABLE[@]}"; do
    IFS='|' read -r name files tests <<< "$g"
    if [[ ${#ONLY[@]} -gt 0 && ! " ${ONLY[*]} " =~ " $name " ]]; then continue; fi
    fargs=()
    for f in $files; do fargs+=(--file "$f"); done
    echo "==> group $name: $files (tests: $tests)"
    mkdir -p "$OUT/$name"
    # shellcheck disable=SC2086
    cargo mutants "${ARGS[@]}" --output "$OUT/$name" "${fargs[@]}" "${EXTRA[@]}" -- $tests
    r=$?
    [[ $r -gt $rc ]] && rc=$r
    dirs+=("$OUT/$name/mutants.out")
  done
  python3 scripts/mutants_summary.py "${dirs[@]}"
  verdict
fi
cargo mutants "${ARGS[@]}" --output "$OUT" "${EXTRA[@]}"
rc=$?
python3 scripts/mutants_summary.py "$OUT/mutants.out"
verdict
