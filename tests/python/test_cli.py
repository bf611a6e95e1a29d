"""The README's inspection commands without a `ros2` command line
(scripts/cp_ros/cli.py), against the real node binary over DDS: each
exits and prints as its `ros2` counterpart would, on success and on the
node's refusal."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cp_ros.peer import Peer, wait_for
from cp_ros.process import start_node

NODE = "/compliant_pivot"
PARAMS = Path(__file__).resolve().parents[2] / "config" / "default.yaml"


def cli(*args, timeout=60):
    r = subprocess.run([sys.executable, "-m", "cp_ros.cli", "--timeout", "10", *args], capture_output=True,
                       text=True, timeout=timeout, env=dict(os.environ))
    return r.returncode, r.stdout + r.stderr


@pytest.fixture
def node(ros_environment, ros_domain, node_binary):
    child = start_node(node_binary, ["--params-file", str(PARAMS)])
    try:
        with Peer("cli_test_probe") as peer:
            peer.wait_node("compliant_pivot", "/", timeout=30.0)
        yield child
    finally:
        child.stop()


def test_param_set_get_and_a_refused_value(node):
    rc, out = cli("param", "set", NODE, "estimator.noise_scale_max", "10.0")
    assert rc == 0 and "Set parameter successful" in out, out
    rc, out = cli("param", "get", NODE, "estimator.noise_scale_max")
    assert rc == 0 and "Parameter value is: 10.0" in out, out
    rc, out = cli("param", "set", NODE, "estimator.noise_scale_max", "0.5")
    assert rc == 1 and "Setting parameter failed" in out and "noise_scale_max" in out, out


def test_trigger_services_goal_and_echo(node):
    rc, out = cli("call", f"{NODE}/stop")
    assert rc == 0 and "success=True" in out, out
    # No sample yet: the tare is refused and the goal too (nothing to estimate from).
    rc, out = cli("call", f"{NODE}/tare")
    assert rc == 1 and "success=False" in out, out
    rc, out = cli("goal", f"{NODE}/manipulate", "--mode", "pivot", "--duration", "2")
    assert rc == 1 and "Goal rejected" in out, out
    rc, out = cli("calibrate", "--file", "/tmp/cp_cli_never_written.yaml")
    assert rc == 1 and "Goal rejected" in out, out
    assert "calibration" in node.output() and "rejected: no end-effector pose yet" in node.output()
    rc, out = cli("echo", "/diagnostics", "-n", "1")
    assert rc == 0 and "status:" in out and "compliant_pivot" in out, out
    wait_for(lambda: node.poll() is None, 1.0, "the node still running")
