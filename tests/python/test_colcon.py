"""colcon finds this repository's packages as a ROS 2 user's workspace holds it.

A fresh workspace in a temporary directory with the repository at
src/compliant_pivot (a symlink: colcon's crawl follows links), then
`colcon list` with the colcon of this venv (scripts/requirements-colcon.txt,
installed by scripts/setup_venv.sh): it must list the node
(compliant_pivot), the interfaces (compliant_pivot_msgs, under msg/, which
colcon finds only through [workspace.metadata.colcon] in Cargo.toml: the
root package.xml stops its crawl) and the node's library crate (a cargo
workspace member), never the tf2_msgs shim (msg/tf2_msgs/COLCON_IGNORE), and
print no traceback (colcon-cargo's member globbing raised one on a member
".").  Without colcon in the venv it is skipped with the reason (failed
under CI, as every missing piece of the environment).  The build is
scripts/colcon_check.sh's (minutes), not this test's.
"""

import importlib.util
import os
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
PLUGINS = ("colcon_core", "colcon_package_information", "colcon_recursive_crawl", "colcon_ros", "colcon_cargo")


def colcon_list(workspace: pathlib.Path) -> subprocess.CompletedProcess:
    colcon = pathlib.Path(sys.executable).parent / "colcon"
    # colcon's own environment: none of a sourced workspace's variables.
    env = {k: v for k, v in os.environ.items() if not k.startswith("COLCON_")}
    return subprocess.run([str(colcon), "--log-base", os.devnull, "list"], cwd=workspace, env=env,
                          capture_output=True, text=True, timeout=120)


def listed(output: str) -> dict:
    """`colcon list` lines (name, path, (type)) as {name: (path, type)}."""
    packages = {}
    for line in output.splitlines():
        parts = line.split("\t")
        if len(parts) == 3:
            packages[parts[0]] = (parts[1], parts[2].strip("()"))
    return packages


@pytest.fixture(scope="module")
def colcon_available(skip_or_fail):
    absent = [name for name in PLUGINS if importlib.util.find_spec(name) is None]
    if absent:
        skip_or_fail(f"colcon is not installed in {sys.prefix} ({', '.join(absent)} missing): "
                     "scripts/setup_venv.sh installs scripts/requirements-colcon.txt")


def test_colcon_lists_node_and_interfaces_not_the_shim(colcon_available, tmp_path):
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "compliant_pivot").symlink_to(REPO, target_is_directory=True)
    result = colcon_list(tmp_path)
    report = f"colcon list (rc {result.returncode}):\n{result.stdout}\n{result.stderr}"
    assert result.returncode == 0, report
    for marker in ("Traceback", "ERROR", "WARNING"):
        assert marker not in result.stdout + result.stderr, report
    packages = listed(result.stdout)
    # ros.ament_cargo (colcon-ros) here; ament_cargo where colcon-ros-cargo is installed.
    assert packages.get("compliant_pivot") in {("src/compliant_pivot", "ros.ament_cargo"),
                                               ("src/compliant_pivot", "ament_cargo")}, report
    assert packages.get("compliant_pivot_msgs") == ("src/compliant_pivot/msg/compliant_pivot_msgs",
                                                    "ros.ament_cmake"), report
    assert packages.get("compliant_pivot_core") == ("src/compliant_pivot/core", "cargo"), report
    assert packages.get("compliant_pivot_sim") == ("src/compliant_pivot/sim", "cargo"), report
    assert "tf2_msgs" not in packages, report
    assert set(packages) == {"compliant_pivot", "compliant_pivot_msgs", "compliant_pivot_core",
                             "compliant_pivot_sim"}, report


def test_the_shim_is_ignored_even_where_colcon_crawls_msg(colcon_available, tmp_path):
    # A user who points colcon at msg/ (older colcon-cargo, or --base-paths)
    # still gets the interfaces and not the shim.
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "msg").symlink_to(REPO / "msg", target_is_directory=True)
    result = colcon_list(tmp_path)
    report = f"colcon list (rc {result.returncode}):\n{result.stdout}\n{result.stderr}"
    assert result.returncode == 0, report
    assert set(listed(result.stdout)) == {"compliant_pivot_msgs"}, report
