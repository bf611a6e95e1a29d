"""The launch files under launch/, without the launch packages (they are not
on the package index): each file is run against stand-ins of the launch_ros
API that record what they are given, and what they name must exist.

Checked: the package and executable are this package's; every parameter file
they name is one in config/ (installed to share/ by Cargo.toml's
install_to_share) and every script one in scripts/; every LaunchConfiguration
is declared, with a description; remaps use the node's private names; the
use_sim_time parameter is typed bool (launch_ros's ParameterValue).
"""

import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
LAUNCH = sorted((REPO / "launch").glob("*.launch.py"))


class Recorded:
    """A stand-in for a launch class: its arguments, kept."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs

    def __repr__(self):
        return f"{type(self).__name__}{self.args}{self.kwargs}"


def _stand_ins():
    names = {
        "launch": ["LaunchDescription"],
        "launch.actions": ["DeclareLaunchArgument", "ExecuteProcess"],
        "launch.substitutions": ["LaunchConfiguration", "PathJoinSubstitution"],
        "launch_ros": [],
        "launch_ros.actions": ["Node"],
        "launch_ros.parameter_descriptions": ["ParameterValue"],
        "launch_ros.substitutions": ["FindPackageShare"],
    }
    mods = {}
    for mod, classes in names.items():
        m = types.ModuleType(mod)
        for c in classes:
            setattr(m, c, type(c, (Recorded,), {}))
        mods[mod] = m
    return mods


def load(path):
    """generate_launch_description() of ``path`` against the stand-ins."""
    saved = {k: sys.modules.get(k) for k in _stand_ins()}
    sys.modules.update(_stand_ins())
    try:
        spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod.generate_launch_description()
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v


def walk(x):
    """Every recorded object reachable from ``x``."""
    if isinstance(x, Recorded):
        yield x
        for a in list(x.args) + list(x.kwargs.values()):
            yield from walk(a)
    elif isinstance(x, (list, tuple)):
        for a in x:
            yield from walk(a)
    elif isinstance(x, dict):
        for a in x.values():
            yield from walk(a)


def kind(o):
    return type(o).__name__


def share_path(o):
    """A PathJoinSubstitution([FindPackageShare(pkg), *parts]) as (pkg, parts)."""
    parts = o.args[0]
    assert kind(parts[0]) == "FindPackageShare", o
    return parts[0].args[0], [str(p) for p in parts[1:]]


def package_name():
    return re.search(r"<name>([^<]+)</name>", (REPO / "package.xml").read_text()).group(1)


def test_there_are_the_three_launch_files():
    assert [p.name for p in LAUNCH] == ["compliant_pivot.launch.py", "mock_demo.launch.py", "two_arms.launch.py"]
    shared = re.search(r"install_to_share = \[(.*)\]", (REPO / "Cargo.toml").read_text()).group(1)
    for d in ("config", "launch", "scripts"):
        assert f'"{d}"' in shared, f"{d}/ is not installed to share/: {shared}"


@pytest.mark.parametrize("path", LAUNCH, ids=lambda p: p.name)
def test_what_a_launch_file_names_exists(path):
    ld = load(path)
    assert kind(ld) == "LaunchDescription"
    objs = list(walk(ld))
    nodes = [o for o in objs if kind(o) == "Node"]
    assert nodes, "no node"
    for n in nodes:
        assert n.kwargs["package"] == package_name()
        assert n.kwargs["executable"] == "compliant_pivot"      # the crate's [[bin]]
        assert n.kwargs["name"] == "compliant_pivot"
        for a, b in n.kwargs.get("remappings", []):
            assert a.startswith("~/") and a[2:] in ("wrench", "ee_pose", "surface_pose", "cmd_twist"), a
            assert b.startswith("/"), b
        for p in n.kwargs["parameters"]:
            if isinstance(p, dict):
                for k, v in p.items():
                    assert k == "use_sim_time" and kind(v) == "ParameterValue" and v.kwargs["value_type"] is bool
    for o in objs:
        if kind(o) == "PathJoinSubstitution":
            pkg, parts = share_path(o)
            assert pkg == package_name()
            assert (REPO / Path(*parts)).is_file(), f"{parts} is not in the package"
    declared = {o.args[0]: o for o in objs if kind(o) == "DeclareLaunchArgument"}
    for o in declared.values():
        assert o.kwargs.get("description"), o
    used = {o.args[0] for o in objs if kind(o) == "LaunchConfiguration"}
    assert used <= set(declared), f"undeclared: {used - set(declared)}"


def test_the_two_arms_load_the_pr2_file_in_their_own_namespaces():
    ld = load(REPO / "launch" / "two_arms.launch.py")
    nodes = [o for o in walk(ld) if kind(o) == "Node"]
    assert sorted(n.kwargs["namespace"] for n in nodes) == ["/left_arm", "/right_arm"]
    pr2 = (REPO / "config" / "pr2.yaml").read_text()
    for n in nodes:
        assert f"{n.kwargs['namespace']}/compliant_pivot:" in pr2
        files = [share_path(p)[1][-1] for p in n.kwargs["parameters"] if not isinstance(p, dict)]
        assert files == ["default.yaml", "pr2.yaml"]
        wrench = dict(n.kwargs["remappings"])["~/wrench"]
        assert wrench[1] == n.kwargs["namespace"][1], (wrench, n.kwargs["namespace"])
