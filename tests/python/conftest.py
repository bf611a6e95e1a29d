"""What the Python tests share: the environment they need, checked in one place.

The tests need the venv of scripts/setup_venv.sh: rclpy and the interface
packages (compliant_pivot_msgs, the tf2_msgs shim), the scripts' project
installed in it (cp_ros, mock_pr2, experiments), and for some the node
binary.  When something is missing, a test module that cannot be imported,
or a test whose fixture cannot find it, is skipped with the reason; under CI
(the environment variable CI set, as CI runs with CI=true) it fails instead,
with the same message: a CI run must not pass by skipping.

Fixtures:
  ros_run_environment  (session, automatic) this run's own ROS_DOMAIN_ID (reserved:
                       cp_ros.env.reserved_domain) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
                       in os.environ;
  ros_domain           another reserved ROS_DOMAIN_ID, for one test (in os.environ), returned;
  ros_environment      rclpy and the interfaces importable, for tests that import them late;
  skip_or_fail         the function that skips a test (fails it under CI) for something missing;
  node_binary          the debug node binary (cp_ros.process.node_binary: $COMPLIANT_PIVOT_BIN,
                       else cargo build);
  headless_binary      the headless runner, debug (cargo build --bin compliant_pivot_headless).
"""

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

SETUP_HINT = "run scripts/setup_venv.sh and use .venv/bin/python -m pytest"


def in_ci() -> bool:
    """CI runs with CI=true; an empty CI, 0, false or no count as unset."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def missing(reason: str):
    """The test environment lacks something: fail under CI, else skip."""
    if in_ci():
        pytest.fail(f"{reason} (CI is set: a missing environment fails instead of skipping)", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


_problem = []


def environment_problem():
    """None when the scripts' project, rclpy and the interfaces all import;
    else what is missing (checked once)."""
    if not _problem:
        _problem.append(_check_imports())
    return _problem[0]


def _check_imports():
    groups = [
        (("cp_ros", "cp_ros.process", "mock_pr2", "experiments"), "the scripts' Python project (scripts/pyproject.toml)"),
        (("rclpy", "rclpy.action", "compliant_pivot_msgs.msg", "compliant_pivot_msgs.action", "tf2_msgs.msg",
          "cp_ros.peer"), "rclpy / compliant_pivot_msgs"),
    ]
    for modules, what in groups:
        for name in modules:
            try:
                importlib.import_module(name)
            except Exception as exc:  # ImportError, or a typesupport library that fails to load
                return f"{what} not importable with {sys.executable} ({name}: {exc!r}); {SETUP_HINT}"
    return None


# ---------------------------------------------------------------------------
# A test module that does not import: when the environment is incomplete, one
# item that skips (or, under CI, fails) with the reason, instead of a
# collection error; with a complete environment the import error stands.

class _EnvironmentMissing(pytest.Item):
    def __init__(self, *, problem, **kw):
        super().__init__(**kw)
        self.problem = problem

    def runtest(self):
        missing(self.problem)

    def reportinfo(self):
        return self.path, None, f"{self.path.name}: environment"


class _Module(pytest.Module):
    def collect(self):
        try:
            self.obj  # imports the test module
        except Exception:
            problem = environment_problem()
            if problem is None:
                raise
            return [_EnvironmentMissing.from_parent(self, name="environment", problem=problem)]
        return super().collect()


def pytest_pycollect_makemodule(module_path, parent):
    if module_path.name == "conftest.py":
        return None
    return _Module.from_parent(parent, path=module_path)


# ---------------------------------------------------------------------------
# Fixtures

@pytest.fixture(scope="session", autouse=True)
def ros_run_environment():
    """This run's ROS_DOMAIN_ID (reserved: no parallel run on this machine
    holds it) and discovery on loopback, for every test and the processes it
    starts; restored at the end."""
    try:
        from cp_ros.env import reserved_domain
    except ImportError:  # reported by the modules that need it
        yield None
        return
    with reserved_domain() as domain, pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_DOMAIN_ID", str(domain))
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        yield domain


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID for this test alone, reserved like the run's (set in os.environ)."""
    from cp_ros.env import reserved_domain

    with reserved_domain() as domain:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        yield domain


@pytest.fixture(scope="session")
def skip_or_fail():
    """``skip_or_fail(reason)``: this test's environment lacks something:
    skip it, or fail it under CI (``missing``)."""
    return missing


@pytest.fixture(scope="session")
def ros_environment():
    """rclpy, the interfaces and cp_ros.peer import (else skip, or fail under CI)."""
    problem = environment_problem()
    if problem:
        missing(problem)


def _node_binary(release):
    problem = environment_problem()
    if problem:
        missing(problem)
    from cp_ros.process import node_binary

    try:
        return node_binary(release=release)
    except FileNotFoundError as exc:
        missing(f"node binary: {exc}")
    except subprocess.CalledProcessError as exc:
        pytest.fail(f"building the node binary failed: {exc}", pytrace=False)


@pytest.fixture(scope="session")
def node_binary():
    """The debug node binary ($COMPLIANT_PIVOT_BIN if set, else built with cargo)."""
    return str(_node_binary(release=False))


@pytest.fixture(scope="session")
def headless_binary():
    """The headless runner (src/headless), debug build (cargo build first)."""
    path = ROOT / "target" / "debug" / "compliant_pivot_headless"
    subprocess.run(["cargo", "build", "--quiet", "--bin", "compliant_pivot_headless"], cwd=ROOT, check=True)
    return str(path)
