#!/usr/bin/env bash
# Install the compliant_pivot package into the venv's ament prefix, as colcon
# does for an ament_cargo package (colcon-ros-cargo runs `cargo ament-build`):
#   <venv>/lib/compliant_pivot/compliant_pivot            the executables
#   <venv>/share/compliant_pivot/package.xml, config/     package.xml and the parameter files
#   <venv>/share/ament_index/resource_index/packages/compliant_pivot   the marker
# so that `ros2 run compliant_pivot compliant_pivot`, `ros2 pkg prefix` and
# ament_index_python find it. The venv's ament prefix is the venv itself
# (scripts/setup_venv.sh sets AMENT_PREFIX_PATH for its Python).
#
# Usage: scripts/install_package.sh [--release]   (default: the debug build)
#   VENV=<dir>   the venv (default <repo>/.venv)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="$(realpath -m "${VENV:-$PWD/.venv}")"
VERSION=0.1.11
PROFILE=()
[[ "${1:-}" == "--release" ]] && PROFILE=(--release)
[[ -d "$VENV" ]] || { echo "install_package.sh: no venv at $VENV (run scripts/setup_venv.sh)" >&2; exit 2; }
if ! cargo ament-build --help >/dev/null 2>&1; then
  echo "==> installing cargo-ament-build $VERSION (once)"
  cargo install --locked cargo-ament-build --version "$VERSION"
fi
# It builds (a no-op when up to date), then installs; --bin keeps examples out.
cargo ament-build --install-base "$VENV" -- --locked "${PROFILE[@]}" --bins
# The venv is an ament prefix: its Python (and what it starts: the tests, the
# mock, the node launched from there) gets AMENT_PREFIX_PATH with the venv in
# it and ROS_DISTRO, as a sourced ROS setup file would give them. A .pth line
# runs at interpreter start; its name sorts before the wheels' bootstrapper,
# which re-executes Python with this environment.
SITE="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
cat > "$SITE/compliant_pivot_env.pth" <<'PTH'
import os, sys; _p = [x for x in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if x]; os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(_p if sys.prefix in _p else [sys.prefix] + _p); os.environ.setdefault("ROS_DISTRO", "kilted")
PTH
echo "==> compliant_pivot installed in $VENV (lib/compliant_pivot, share/compliant_pivot)"
