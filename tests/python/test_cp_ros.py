"""The shared helper of the Python peers (scripts/cp_ros), without DDS: the
finiteness check reaches every floating-point field of the node's output
messages, the environment and the binary look-up."""

import sys
import dataclasses
import math
import re

import pytest

from compliant_pivot_msgs.msg import ContactState
from geometry_msgs.msg import Point, PoseWithCovarianceStamped, TwistStamped, WrenchStamped
from visualization_msgs.msg import Marker, MarkerArray

from cp_ros import env, process
from cp_ros.messages import (assert_finite, float_fields, is_zero_twist, non_finite_fields, stamp_ns, stamp_s,
                             twist_values)

# Floating-point values per message, counted from the .msg definitions:
# ContactState x_c theta_c f_c k_s, covariance[16], x_e y_e theta_e f_e tau_e,
# innovation[3], nis, x_d theta_d f_d, error[3], command[3].
FLOAT_COUNTS = {ContactState: 4 + 16 + 5 + 3 + 1 + 3 + 3 + 3, TwistStamped: 6, WrenchStamped: 6,
                PoseWithCovarianceStamped: 7 + 36}


def set_path(msg, path, value):
    """Set the value at a float_fields path (``pose.covariance[3]``, ``x_c``)."""
    *parents, leaf = path.split(".")
    for part in parents:
        name, index = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part).groups()
        msg = getattr(msg, name)
        if index is not None:
            msg = msg[int(index)]
    name, index = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", leaf).groups()
    if index is None:
        setattr(msg, name, value)
    else:
        getattr(msg, name)[int(index)] = value


@pytest.mark.parametrize("msg_type", list(FLOAT_COUNTS), ids=lambda t: t.__name__)
def test_every_float_field_is_checked(msg_type):
    paths = [p for p, _ in float_fields(msg_type())]
    assert len(paths) == len(set(paths)) == FLOAT_COUNTS[msg_type]
    assert non_finite_fields(msg_type()) == []
    for path in paths:
        for bad in (math.nan, math.inf, -math.inf):
            msg = msg_type()
            set_path(msg, path, bad)
            assert non_finite_fields(msg) == [f"{path} = {bad}"]


def test_arrays_of_nested_messages_and_the_assertion():
    markers = MarkerArray(markers=[Marker(), Marker(points=[Point(), Point(y=math.nan)])])
    assert non_finite_fields(markers) == ["markers[1].points[1].y = nan"]
    assert assert_finite([TwistStamped(), WrenchStamped()], "outputs") == 12
    with pytest.raises(AssertionError, match=r"~/markers: MarkerArray #1: markers\[1\]\.points\[1\]\.y = nan"):
        assert_finite([MarkerArray(), markers], "~/markers")


def test_dataclass_messages_of_a_plain_dds_peer():
    """cyclonedds' IdlStruct types are dataclasses: walked by their fields."""
    @dataclasses.dataclass
    class Vec:
        x: float = 0.0
        n: int = 0

    @dataclasses.dataclass
    class Msg:
        v: Vec = dataclasses.field(default_factory=Vec)
        cov: list = dataclasses.field(default_factory=lambda: [0.0] * 4)
        name: str = ""

    assert [p for p, _ in float_fields(Msg())] == ["v.x", "cov[0]", "cov[1]", "cov[2]", "cov[3]"]
    assert non_finite_fields(Msg(cov=[0.0, math.nan, 0.0, 0.0])) == ["cov[1] = nan"]
    with pytest.raises(TypeError):
        list(float_fields(object()))


def test_stamps_and_twists():
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 500_000_000
    assert stamp_ns(msg) == 12_500_000_000 and stamp_s(msg) == 12.5
    assert is_zero_twist(msg)
    msg.twist.angular.z = -0.0
    assert is_zero_twist(msg)
    msg.twist.angular.z = 1e-12
    assert not is_zero_twist(msg) and twist_values(msg) == (0.0, 0.0, 0.0, 0.0, 0.0, 1e-12)


def test_ros_env():
    e = env.ros_env(base={"PATH": "/bin", "ROS_DOMAIN_ID": "7"})
    assert e == {"PATH": "/bin", "ROS_DOMAIN_ID": "7", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    assert env.ros_env(42, base={})["ROS_DOMAIN_ID"] == "42"
    lo, hi = env.DOMAIN_RANGE
    assert lo <= int(env.ros_env(base={"ROS_DOMAIN_ID": "7"}, inherit_domain=False)["ROS_DOMAIN_ID"]) <= hi


def test_reserved_domains_differ():
    with env.reserved_domain() as a, env.reserved_domain() as b:
        assert a != b and all(env.DOMAIN_RANGE[0] <= d <= env.DOMAIN_RANGE[1] for d in (a, b))


def test_node_binary_given_but_missing(monkeypatch, tmp_path):
    monkeypatch.setenv(process.BIN_ENV, str(tmp_path / "nothing"))
    with pytest.raises(FileNotFoundError, match="COMPLIANT_PIVOT_BIN"):
        process.node_binary()
    monkeypatch.setenv(process.BIN_ENV, "/bin/true")
    assert str(process.node_binary(release=True)) == "/bin/true"


def test_child_output_and_stop():
    # The child sets SIGINT's default action itself before it writes: an
    # ignored SIGINT is inherited through exec (a suite started from a
    # non-interactive shell's background job has it), and with `sh -c` the
    # signal could also land before the `exec`. Then `err` on stderr means
    # the SIGINT that follows finds it ready.
    child = process.Child([sys.executable, "-c", (
        "import signal, sys, time\n"
        "signal.signal(signal.SIGINT, signal.SIG_DFL)\n"
        "print('out', flush=True)\n"
        "print('err', file=sys.stderr, flush=True)\n"
        "time.sleep(30)\n")])
    assert child.wait_output("err", 5) and "out" in child.output()
    assert child.stop(timeout=5) == -2   # SIGINT
    assert child.poll() == -2
