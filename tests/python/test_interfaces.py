"""The Python ROS 2 set-up works: the checks of scripts/check_interfaces.py.

Run with the venv made by scripts/setup_venv.sh:

    .venv/bin/python -m pytest tests/python/test_interfaces.py

Each round trip gets its own random ROS_DOMAIN_ID and its own rclpy context,
with DDS on loopback, so it neither disturbs nor sees other runs.
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "check_interfaces.py"

try:
    import rclpy  # noqa: F401
except ImportError:  # not the venv's interpreter
    if os.environ.get("CI"):
        raise
    pytest.skip("rclpy not importable: run scripts/setup_venv.sh and use .venv/bin/python",
                allow_module_level=True)


def _load_checks():
    spec = importlib.util.spec_from_file_location("check_interfaces", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


checks = _load_checks()

# lark (used by rosidl_parser inside rclpy) imports deprecated sre_* modules.
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")


@pytest.fixture
def domain_id(monkeypatch):
    domain = checks.pick_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return domain


def test_imports():
    checks.check_imports()


def test_pubsub_round_trip_contact_state_and_tf(domain_id):
    checks.check_pubsub(domain_id, timeout=10.0)


def test_action_round_trip_manipulate(domain_id):
    checks.check_action(domain_id, timeout=10.0)


def test_check_script_passes_from_any_cwd(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_")}
    result = subprocess.run([sys.executable, str(SCRIPT), "--timeout", "10"],
                            cwd=tmp_path, env=env, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "all checks passed" in result.stdout
