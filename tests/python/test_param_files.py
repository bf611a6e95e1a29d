"""The node binary's parameter files, checked as rcl checks them: a bad
file exits non-zero naming the key and the file, ``--check-params`` reports
every error and applies ``-p``, a good file passes.  The binary and files
only, no rclpy peer (conftest.py's node_binary; ros_domain keeps a node
that does start off other tests' domains)."""

import os
import subprocess
import tempfile
from pathlib import Path

import pytest


def write_params(text):
    f = tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False, prefix="cp_params_")
    f.write(text)
    f.close()
    return f.name


@pytest.mark.parametrize("body,key", [
    ("compliant_pivot:\n  ros__parameters:\n    controller:\n      regulation_gains: [-1.0, 1.0, 0.7]\n",
     "controller.regulation_gains"),
    ("/**:\n  ros__parameters:\n    timeouts:\n      wrench: -0.5\n", "timeouts.wrench"),
    ("compliant_pivot:\n  ros__parameters:\n    controller:\n      regulaton_gains: [1.0, 1.0, 0.7]\n",
     "controller.regulaton_gains"),
])
def test_bad_parameter_file_exits_non_zero_naming_the_key(node_binary, ros_domain, body, key):
    path = write_params(body)
    try:
        p = subprocess.run([node_binary, "--ros-args", "--params-file", path], capture_output=True, text=True, timeout=20)
        out = p.stdout + p.stderr
        assert p.returncode != 0
        assert key in out and os.path.basename(path) in out, out
        p = subprocess.run([node_binary, "--check-params", path], capture_output=True, text=True, timeout=20)
        assert p.returncode != 0 and key in p.stdout + p.stderr
    finally:
        os.unlink(path)


def test_check_params_reports_every_error_and_applies_p(node_binary, ros_domain):
    """As rcl: --check-params builds the start-up configuration (the file, then
    -p), and a file with three errors reports all three."""
    path = write_params("compliant_pivot:\n  ros__parameters:\n    estimator:\n      ks_initial: -1.0\n"
                        "      nis_gate: x\n    safety:\n      max_speed_typo: 1.0\n")
    try:
        p = subprocess.run([node_binary, "--check-params", path], capture_output=True, text=True, timeout=20)
        out = p.stdout + p.stderr
        assert p.returncode != 0 and "3 errors" in out, out
        for key in ("estimator.ks_initial", "estimator.nis_gate", "safety.max_speed_typo"):
            assert key in out, out
    finally:
        os.unlink(path)
    ok = str(Path(__file__).resolve().parents[2] / "config" / "default.yaml")
    p = subprocess.run([node_binary, "--check-params", ok, "--ros-args", "-p", "estimator.ks_min:=50.0"],
                       capture_output=True, text=True, timeout=20)
    out = p.stdout + p.stderr
    assert p.returncode != 0 and "estimator.ks_min" in out and "estimator.ks_max" in out, out
    p = subprocess.run([node_binary, "--check-params", ok, "--ros-args", "-p", "estimator.ks_min:=0.05"],
                       capture_output=True, text=True, timeout=20)
    assert p.returncode == 0 and "1 -p overrides" in p.stdout, p.stdout + p.stderr


def test_good_parameter_file_checks_and_p_overrides(node_binary, ros_domain):
    path = write_params("/**:\n  ros__parameters:\n    use_sim_time: false\n"
                        "compliant_pivot:\n  ros__parameters:\n    controller:\n      regulation_gains: [0.5, 0.5, 0.5]\n")
    try:
        p = subprocess.run([node_binary, "--check-params", path], capture_output=True, text=True, timeout=20)
        assert p.returncode == 0, p.stdout + p.stderr
    finally:
        os.unlink(path)
    p = subprocess.run([node_binary, "--ros-args", "-p", "controller.max_twist:=[0.1, -1.0, 0.05]"],
                       capture_output=True, text=True, timeout=20)
    assert p.returncode != 0 and "controller.max_twist" in p.stdout + p.stderr
    p = subprocess.run([node_binary, "--help"], capture_output=True, text=True, timeout=20)
    assert p.returncode == 0 and "controller.regulation_gains" in p.stdout and "timeouts.wrench" in p.stdout
