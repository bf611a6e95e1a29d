#!/usr/bin/env bash
# Check that this repository builds "the usual way": in a fresh colcon
# workspace (a temporary directory) holding a copy of this work tree at
# src/compliant_pivot (git's tracked files and the untracked ones it does not
# ignore: what a clone has, with the edits not yet committed),
#
#   1. `colcon list` finds the node (compliant_pivot, ament_cargo), the
#      interfaces (compliant_pivot_msgs, ros.ament_cmake) and the node's
#      library crate (compliant_pivot_core, a cargo workspace member), does not
#      offer the tf2_msgs shim (msg/tf2_msgs, COLCON_IGNORE), and prints no
#      traceback or error;
#   2. unless --list-only: `colcon build` builds them all, with no system ROS:
#      the interfaces against the ROS 2 wheels of the venv (scripts/
#      setup_venv.sh; ament_cmake and rosidl come from those wheels), the node
#      with colcon-ros-cargo's `cargo ament-build`; then, after sourcing
#      install/setup.bash, compliant_pivot_msgs imports from install/, and the
#      node is found through the ament index as `ros2 run` finds it
#      (<prefix>/lib/compliant_pivot/compliant_pivot) and runs
#      (--print-params).
#
# colcon comes from PyPI, pinned (scripts/requirements-colcon-build.txt:
# colcon-core, colcon-ros, colcon-cargo, colcon-ros-cargo with the
# cargo-ament-build wheel, and the usual extensions), in a venv of its own,
# build/colcon_check/venv, made once and reused.  Needs a network to PyPI the
# first time; the build needs cargo, a C/C++ compiler and crates.io (or
# cargo's cache).  What it does not check: a build against a system ROS
# install (none here), `ros2 run`/`ros2 launch` themselves (the wheels have
# no `ros2` command line).
#
# Usage: scripts/colcon_check.sh [--list-only] [--keep]
#   --list-only   only step 1 (a few seconds once colcon is installed)
#   --keep        keep the temporary workspace (its path is printed)
#   VENV=<dir>         the ROS venv to build the interfaces against (default
#                      <repo>/.venv; scripts/setup_venv.sh --no-check is run)
#   COLCON_VENV=<dir>  colcon's venv (default <repo>/build/colcon_check/venv)
#   PYTHON=<exe>       interpreter to create colcon's venv with (default python3)
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
LIST_ONLY=0
KEEP=0
for arg in "$@"; do
  case "$arg" in
    --list-only) LIST_ONLY=1 ;;
    --keep) KEEP=1 ;;
    -h|--help) sed -n '2,37p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "colcon_check.sh: unknown argument: $arg (see --help)" >&2; exit 2 ;;
  esac
done
say() { printf '==> %s\n' "$*"; }
fail() { printf 'colcon_check.sh: FAIL: %s\n' "$*" >&2; exit 1; }
# The wheels' bootstrapper guard and a foreign PYTHONPATH must not leak in.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE PYTHONPATH PYTHONHOME

# --- colcon, in its own venv ------------------------------------------------
COLCON_VENV="$(realpath -m "${COLCON_VENV:-$REPO/build/colcon_check/venv}")"
COLCON_REQ="$REPO/scripts/requirements-colcon-build.txt"
STAMP="$COLCON_VENV/.requirements.sha256"
REQ_HASH="$(cat "$COLCON_REQ" "$REPO/scripts/requirements-colcon.txt" | sha256sum | cut -d' ' -f1)"
if [[ ! -x "$COLCON_VENV/bin/colcon" || "$(cat "$STAMP" 2>/dev/null)" != "$REQ_HASH" ]]; then
  [[ -x "$COLCON_VENV/bin/python" ]] || {
    say "creating colcon's venv $COLCON_VENV"
    "${PYTHON:-python3}" -m venv "$COLCON_VENV"
  }
  say "installing colcon (${COLCON_REQ#"$REPO"/})"
  "$COLCON_VENV/bin/python" -m pip install --disable-pip-version-check --no-input \
    --progress-bar off -q -r "$COLCON_REQ"
  echo "$REQ_HASH" > "$STAMP"
fi
COLCON="$COLCON_VENV/bin/colcon"
say "colcon: $("$COLCON_VENV/bin/python" -m pip list --disable-pip-version-check 2>/dev/null |
  awk '/^colcon-(core|ros|cargo|ros-cargo) /{printf "%s %s  ", $1, $2}')"

# --- a fresh workspace ------------------------------------------------------
WS="$(mktemp -d "${TMPDIR:-/tmp}/colcon_check.XXXXXX")"
if [[ $KEEP == 1 ]]; then
  trap 'echo "==> workspace kept: $WS"' EXIT
else
  trap 'rm -rf "$WS"' EXIT
fi
mkdir -p "$WS/src/compliant_pivot"
(cd "$REPO" && git ls-files -z -co --exclude-standard |
   tar -c --null --ignore-failed-read -T - -f - 2> /dev/null) | tar -x -C "$WS/src/compliant_pivot"
say "workspace $WS, the repository at src/compliant_pivot"
cd "$WS"

# --- 1. discovery -----------------------------------------------------------
# (colcon-ros-cargo types the node ament_cargo only where `cargo ament-build`
# runs: the cargo-ament-build wheel's binary is in colcon's venv.)
export PATH="$COLCON_VENV/bin:$PATH"
LIST="$("$COLCON" --log-base /dev/null list 2>&1)" || { echo "$LIST"; fail "colcon list exited non-zero"; }
echo "$ colcon list"
echo "$LIST"
grep -q -E 'Traceback|ERROR|WARNING' <<< "$LIST" && fail "colcon list printed a traceback, an error or a warning (above)"
expect() {  # name path type
  grep -q -P "^$1\t$2\t\($3\)\$" <<< "$LIST" || fail "colcon list does not list $1 at $2 ($3)"
}
expect compliant_pivot src/compliant_pivot ament_cargo
expect compliant_pivot_msgs src/compliant_pivot/msg/compliant_pivot_msgs 'ros\.ament_cmake'
expect compliant_pivot_core src/compliant_pivot/core cargo
expect compliant_pivot_sim src/compliant_pivot/sim cargo
grep -q -P '^tf2_msgs\t' <<< "$LIST" && fail "colcon list offers the tf2_msgs shim (it would shadow the real tf2_msgs)"
[[ "$(wc -l <<< "$LIST")" == 4 ]] || fail "colcon list lists other packages than the four expected"
say "discovery: compliant_pivot, compliant_pivot_msgs, compliant_pivot_core, compliant_pivot_sim; no tf2_msgs"
[[ $LIST_ONLY == 1 ]] && { say "ok (--list-only)"; exit 0; }

# --- 2. build, against the ROS 2 wheels of the venv ---------------------------
VENV="$(realpath -m "${VENV:-$REPO/.venv}")"
VENV="$VENV" "$REPO/scripts/setup_venv.sh" --no-check > "$WS/setup_venv.log" 2>&1 ||
  { tail -n 30 "$WS/setup_venv.log" >&2; fail "scripts/setup_venv.sh failed"; }
say "colcon build (interfaces against the wheels in $VENV; the node with cargo ament-build)"
t=$SECONDS
# ament_cmake, rosidl and cmake are the wheels' (the venv is the underlay, as
# /opt/ros/<distro> would be); cargo-ament-build is the wheel in colcon's venv.
# Not --locked, as a plain `colcon build` is not: colcon-ros-cargo writes a
# [patch.crates-io] for every Rust package of the underlay (here the
# compliant_pivot that scripts/install_package.sh put in the venv; on a
# user's machine, this workspace's own install/ once sourced), cargo records
# the unused patch in Cargo.lock, and --locked refuses that write.
if ! env AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" \
      PATH="$VENV/bin:$PATH" \
      "$COLCON" build --event-handlers console_cohesion+ \
      --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$VENV/bin/python" \
      -DPython3_FIND_VIRTUALENV=ONLY > "$WS/build.log" 2>&1; then
  tail -n 60 "$WS/build.log" >&2
  fail "colcon build failed (log above; --keep keeps $WS/log)"
fi
grep -E '^(Finished|Failed|Summary)' "$WS/build.log" || true
say "built in $((SECONDS - t)) s"
[[ -e install/tf2_msgs ]] && fail "tf2_msgs was built into install/"
for f in compliant_pivot/lib/compliant_pivot/compliant_pivot \
         compliant_pivot/share/compliant_pivot/package.xml \
         compliant_pivot/share/compliant_pivot/config/default.yaml \
         compliant_pivot/share/ament_index/resource_index/packages/compliant_pivot \
         compliant_pivot_msgs/share/ament_index/resource_index/packages/compliant_pivot_msgs; do
  [[ -e "install/$f" ]] || fail "install/$f missing after colcon build"
done

# As a user would: source the overlay, then import and run from it.
# (The venv's own copies must not answer: the check is on install/.)
set +u
# shellcheck disable=SC1091
source install/setup.bash
set -u
"$VENV/bin/python" - "$WS/install" <<'PY' || fail "compliant_pivot_msgs does not import from install/"
import pathlib, sys
install = pathlib.Path(sys.argv[1]).resolve()
import compliant_pivot_msgs.msg as m, compliant_pivot_msgs.action as a
where = pathlib.Path(m.__file__).resolve()
assert install in where.parents, f"compliant_pivot_msgs.msg imported from {where}, not from {install}"
m.ContactState(); a.Manipulate.Goal()
print(f"    compliant_pivot_msgs from {where.relative_to(install)}: ContactState, Manipulate ok")
PY
PREFIX=""
IFS=: read -r -a PREFIXES <<< "${AMENT_PREFIX_PATH:-}"
for p in "${PREFIXES[@]}"; do
  [[ -e "$p/share/ament_index/resource_index/packages/compliant_pivot" ]] && { PREFIX="$p"; break; }
done
[[ "$PREFIX" == "$WS/install/compliant_pivot" ]] ||
  fail "the ament index finds compliant_pivot in '$PREFIX', not in install/compliant_pivot"
"$PREFIX/lib/compliant_pivot/compliant_pivot" --print-params > "$WS/params.txt" ||
  fail "the installed node does not run (--print-params)"
say "ros2-run lookup: $(realpath --relative-to="$WS" "$PREFIX/lib/compliant_pivot/compliant_pivot") runs ($(wc -l < "$WS/params.txt") lines of --print-params)"
say "ok: colcon list and colcon build"
