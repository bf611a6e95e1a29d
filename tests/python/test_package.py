"""The ament package install (scripts/install_package.sh, run by test.sh and
demo.sh): the node is found through the ament index exactly as `ros2 run`
finds an executable (`<prefix>/lib/<package>/<executable>` of
`get_package_prefix`), its parameter files in the package's share directory,
and the environment of the venv needs no variable set by hand.  Issue "A real
ROS 2 package", point 1."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cp_ros.peer import Peer
from cp_ros.process import Child

ament = pytest.importorskip("ament_index_python.packages")


def installed_or_missing(skip_or_fail):
    try:
        return Path(ament.get_package_prefix("compliant_pivot"))
    except Exception as exc:  # PackageNotFoundError, or no AMENT_PREFIX_PATH
        skip_or_fail(f"compliant_pivot is not installed in the ament index ({exc!r}); run scripts/install_package.sh")


def test_the_index_has_the_package_its_executable_and_its_config(skip_or_fail):
    prefix = installed_or_missing(skip_or_fail)
    assert prefix == Path(sys.prefix), f"installed in {prefix}, not in the venv {sys.prefix}"
    exe = prefix / "lib" / "compliant_pivot" / "compliant_pivot"
    assert exe.is_file() and os.access(exe, os.X_OK), exe
    share = Path(ament.get_package_share_directory("compliant_pivot"))
    assert (share / "config" / "default.yaml").is_file()
    assert (share / "config" / "pr2.yaml").is_file()
    xml = (share / "package.xml").read_text()
    assert "<name>compliant_pivot</name>" in xml and "<build_type>ament_cargo</build_type>" in xml
    # `ros2 pkg executables compliant_pivot` lists the files under lib/<package>.
    assert "compliant_pivot" in os.listdir(prefix / "lib" / "compliant_pivot")
    # `ros2 interface show compliant_pivot_msgs/msg/ContactState` reads the index too.
    content, _ = ament.get_resource("rosidl_interfaces", "compliant_pivot_msgs")
    assert "msg/ContactState.msg" in content


def test_the_venv_needs_no_variable_set_by_hand(skip_or_fail):
    installed_or_missing(skip_or_fail)
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "ROS_DISTRO",
                                                            "_ROS_WHEELS_BOOTSTRAP_COMPLETE")}
    code = ("from ament_index_python.packages import get_package_prefix; import os;"
            "print(get_package_prefix('compliant_pivot')); print(os.environ['ROS_DISTRO'])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    prefix, distro = out.stdout.split()
    assert Path(prefix) == Path(sys.prefix) and distro == "kilted"


def test_started_as_ros2_run_starts_it(skip_or_fail, ros_domain):
    prefix = installed_or_missing(skip_or_fail)
    exe = prefix / "lib" / "compliant_pivot" / "compliant_pivot"
    config = Path(ament.get_package_share_directory("compliant_pivot")) / "config"
    node = Child([exe, "--ros-args", "--params-file", config / "default.yaml", "--params-file", config / "pr2.yaml",
                  "-r", "__node:=installed_pivot"])
    peer = Peer("package_peer")
    try:
        peer.wait_node("installed_pivot")
        assert node.poll() is None, node.output()
        # Built for the venv's distribution: no ROS_DISTRO warning at start.
        assert "ROS_DISTRO is not set" not in node.output()
        assert "built for" not in node.output() or "matches" in node.output()
    finally:
        peer.close()
        assert node.stop() == 0, node.output()
