#!/usr/bin/env bash
# Mutation testing of the math (issue "Tests that pin every equation"):
# cargo-mutants over compliant_pivot_core (model, EKF, estimator, controller,
# measurement forming, safety, the mode machine, parameter validation), run in
# shards so a slice fits a session on two cores, and a summary per file.
#
# Usage: scripts/mutants.sh [--shard K/N] [--out DIR] [--list] [-- extra cargo-mutants args]
#   --shard K/N   run only shard K of N (0-based), e.g. 0/8; default: all
#   --out DIR     write the results under DIR/mutants.out (default: ./mutants.out)
#   --list        list the mutants and exit
# Results: mutants.out/ (cargo-mutants' own), and the summary on stdout.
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
while [[ $# -gt 0 ]]; do
  case "$1" in
    --shard) ARGS+=(--shard "$2"); shift 2 ;;
    --out) OUT="$2"; ARGS+=(--output "$2"); shift 2 ;;
    --list) exec cargo mutants "${ARGS[@]}" --list ;;
    --) shift; ARGS+=("$@"); break ;;
    *) echo "mutants.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
# cargo-mutants exits 2 when mutants are missed: report, do not stop here.
set +e
cargo mutants "${ARGS[@]}"
rc=$?
set -e
python3 scripts/mutants_summary.py "$OUT/mutants.out"
exit $rc
