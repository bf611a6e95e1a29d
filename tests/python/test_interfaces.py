"""The Python ROS 2 set-up works: the checks of scripts/check_interfaces.py.

Run with the venv made by scripts/setup_venv.sh:

    .venv/bin/python -m pytest tests/python/test_interfaces.py

Each round trip gets its own random ROS_DOMAIN_ID and its own rclpy context,
with DDS on loopback, so it neither disturbs nor sees other runs.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import check_interfaces as checks

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "check_interfaces.py"

pytestmark = [
    # rclpy and the interfaces importable (conftest.py: else skipped, or failed under CI).
    pytest.mark.usefixtures("ros_environment"),
    # lark (used by rosidl_parser inside rclpy) imports deprecated sre_* modules.
    pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning"),
]


def test_imports():
    checks.check_imports()


def test_pubsub_round_trip_contact_state_and_tf(ros_domain):
    checks.check_pubsub(ros_domain, timeout=10.0)


def test_action_round_trip_manipulate(ros_domain):
    checks.check_action(ros_domain, timeout=10.0)


def test_check_script_passes_from_any_cwd(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
    result = subprocess.run([sys.executable, str(SCRIPT), "--timeout", "10"],
                            cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "all checks passed" in result.stdout
