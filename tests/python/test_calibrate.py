"""``~/calibrate`` over real DDS: the node binary and the rclpy mock PR2
(scripts/mock_pr2_node.py) in lock-step simulated time, a grasp and a tool
the node is not told (the mock's parameters: rest offset 0.08 rad, a linear
0.3 N m/rad spring, a 0.6 kg tool, a sensor bias), an rclpy action client.

Checks: the goal succeeds with feedback through its phases and ~/state in
MODE_CALIBRATE; each value is within 4 reported std of the truth; the
run-time parameters it applied come on /parameter_events and from
get_parameters; the parameter file is the result's text, and a node started
with ``--params-file`` of it holds the values.  And a cancel: CANCELED,
zero twists from then on, no parameter changed.

The mock steps at 250 Hz: lock-step costs a DDS round trip per step, and a
wrist sensor's rate is the calibration's to cope with (its times are
seconds, not samples).

Run with the venv of scripts/setup_venv.sh (the Calibrate action built in it).
"""

import os
import sys
import tempfile
import time
from pathlib import Path

import pytest

from cp_ros.peer import Peer, reliable_qos, send_goal, wait_for
from cp_ros.process import Child, start_node

pytestmark = [pytest.mark.usefixtures("ros_environment"),
              pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")]

REPO = Path(__file__).resolve().parents[2]
MOCK = REPO / "scripts" / "mock_pr2_node.py"
NODE = "/compliant_pivot"
NODE_ARGS = ["--params-file", str(REPO / "config" / "default.yaml"),
             "-r", "~/wrench:=/pr2/l_wrist_ft", "-r", "~/ee_pose:=/pr2/l_gripper_tool_pose",
             "-r", "~/surface_pose:=/pr2/table_tag_pose", "-r", "~/cmd_twist:=/pr2/l_arm_twist"]
# The truths, in the mock's frames (the sensor's mount: no rotation, -0.18 m along x).
THETA_0, KS, MASS = 0.08, 0.3, 0.6
TOOL_COM_EE = [0.03, 0.01, -0.02]
SENSOR_TRANSLATION = [-0.18, 0.0, 0.0]
BIAS = [0.6, -0.4, 1.1, 0.02, -0.015, 0.01]
# The mock's default tag jitter (1 mm, 2 mrad at 20 Hz) stays on: the grasp
# fit weighs each plateau's height and angle by the tag's noise.
MOCK_ARGS = ["--lockstep", "--step-timeout", "10", "--seed", "3",
             "--set", "node.loop_rate=250", "--set", "node.pose_rate=250",
             "--set", f"physics.theta_0={THETA_0}", "--set", f"physics.spring_k0={KS}",
             "--set", "physics.spring_c3=0.0", "--set", f"physics.tool_mass={MASS}",
             "--set", "physics.tool_com=[{}]".format(",".join(map(str, TOOL_COM_EE))),
             "--set", "physics.sensor_bias_force=[{}]".format(",".join(map(str, BIAS[:3]))),
             "--set", "physics.sensor_bias_torque=[{}]".format(",".join(map(str, BIAS[3:])))]
RUNTIME = ["sensor.tool_mass", "sensor.tool_com", "sensor.noise_covariance", "sensor.noise_correlation_time",
           "estimator.theta_0", "estimator.ks_initial"]
# Wall-clock bound of the calibration (about 40 s of sim time; lock-step at
# 250 Hz runs near real time, slower on a loaded machine).
WALL_BOUND = 300.0


def _param_numbers(v):
    """A ParameterValue's numbers (a double: one)."""
    from rcl_interfaces.msg import ParameterType
    if v.type == ParameterType.PARAMETER_DOUBLE:
        return [v.double_value]
    return list(v.double_array_value)


def get_params(peer, names, node=NODE, timeout=10.0):
    from rcl_interfaces.srv import GetParameters
    got = peer.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names),
                    timeout=timeout).values
    return {n: _param_numbers(v) for n, v in zip(names, got)}


@pytest.fixture
def system(node_binary, ros_domain):
    """The mock in lock-step and the node on its /clock; stopped at the end."""
    children = []

    def start_system():
        mock = Child([sys.executable, str(MOCK), *MOCK_ARGS], own_group=True)
        children.append(mock)
        node = start_node(node_binary, ros_args=NODE_ARGS, params=["use_sim_time:=true"])
        children.append(node)
        return node, mock

    yield start_system
    for c in reversed(children):
        c.stop()
        print(f"--- output (rc={c.returncode}) ---\n{c.output()[-4000:]}")


def test_calibrate_over_dds_finds_the_untold_truths_applies_and_writes_them(system, node_binary):
    import yaml
    from compliant_pivot_msgs.action import Calibrate
    from compliant_pivot_msgs.msg import ContactState
    from rcl_interfaces.msg import ParameterEvent
    from action_msgs.msg import GoalStatus

    with tempfile.TemporaryDirectory(prefix="cp_calibrate_") as tmp:
        path = os.path.join(tmp, "grasp.yaml")
        node, mock = system()
        with Peer("calibrate_client", spin_timeout=0.02) as peer:
            events = peer.record(ParameterEvent, "/parameter_events", reliable_qos(100))
            states = peer.record(ContactState, f"{NODE}/state", reliable_qos(100))
            # Samples formed: the grasp point at the mock's start (0.1 m above the table).
            wait_for(lambda: any(abs(m.y_e - 0.1) < 0.01 for _, m in list(states)) or None, 60,
                     "~/state of samples from the mock in lock-step")
            before = get_params(peer, ["estimator.theta_0", "estimator.ks_initial", "sensor.tool_mass"])
            client = peer.action_client(Calibrate, f"{NODE}/calibrate")
            run = send_goal(client, Calibrate.Goal(parameter_file=path), timeout=30)
            assert run.accepted
            t0 = time.monotonic()
            res = run.result(timeout=WALL_BOUND)
            wall = time.monotonic() - t0
            r = res.result
            assert res.status == GoalStatus.STATUS_SUCCEEDED, r.message
            assert r.success, r.message
            print(f"calibrated over DDS in {wall:.1f} s of wall time: {r.message}")
            values = {v.name: v for v in r.values}
            for v in r.values:
                print(f"  {v.name} [{v.frame}]: {list(v.value)} +- {list(v.std)}")

            def within(name, k, truth):
                v = values[name]
                got, std = v.value[k], v.std[k]
                assert std > 0 and abs(got - truth) <= 4 * std, f"{name}[{k}]: {got} +- {std}, truth {truth}"

            within("estimator.theta_0", 0, THETA_0)
            within("estimator.ks_initial", 0, KS)
            within("sensor.tool_mass", 0, MASS)
            for k in range(3):
                within("sensor.tool_com", k, TOOL_COM_EE[k] - SENSOR_TRANSLATION[k])
            for k in range(6):
                within("bias", k, BIAS[k])
            assert values["estimator.theta_0"].frame == "grasp"
            assert values["sensor.tool_com"].frame == "l_force_torque_link"
            # Feedback through the phases; ~/state said MODE_CALIBRATE meanwhile.
            phases = {f.feedback.phase for _, f in run.feedback}
            assert {"free_space", "approach", "excite", "release"} <= phases, phases
            assert any(m.mode == ContactState.MODE_CALIBRATE for _, m in list(states))
            # The applied parameters: announced on /parameter_events and served.
            ev = wait_for(lambda: next((e for _, e in list(events) if e.node == NODE and
                                        set(RUNTIME) <= {p.name for p in e.changed_parameters}), None),
                          10, "the calibration's parameters on /parameter_events")
            announced = {p.name: _param_numbers(p.value) for p in ev.changed_parameters}
            served = get_params(peer, RUNTIME)
            assert served == {n: announced[n] for n in RUNTIME}
            assert served["estimator.theta_0"] == list(values["estimator.theta_0"].value)
            assert served["estimator.ks_initial"] == list(values["estimator.ks_initial"].value)
            assert served["sensor.tool_mass"] != before["sensor.tool_mass"]
            # The file: the result's text, ros2 param dump's layout.
            assert Path(path).read_text() == r.parameters
            doc = yaml.safe_load(open(path))
            params = doc[NODE]["ros__parameters"]
            assert params["estimator"]["theta_0"] == served["estimator.theta_0"][0]
            assert params["sensor"]["tool_mass"] == served["sensor.tool_mass"][0]
            # The node stops; another started with --params-file of it holds the values.
            node.stop()
            again = start_node(node_binary, ros_args=["--params-file", path])
            try:
                wait_for(lambda: (NODE.strip("/"), "/") in peer.node.get_node_names_and_namespaces() or None,
                         30, "the second node")
                reloaded = wait_for(lambda: _try(lambda: get_params(peer, RUNTIME, timeout=5)), 30,
                                    "the second node's parameters")
                assert reloaded == served
            finally:
                again.stop()


def _try(f):
    try:
        return f()
    except Exception:
        return None


def test_a_cancelled_calibration_gives_a_zero_twist_and_changes_nothing(system):
    from action_msgs.msg import GoalStatus
    from compliant_pivot_msgs.action import Calibrate
    from compliant_pivot_msgs.msg import ContactState
    from geometry_msgs.msg import TwistStamped

    from cp_ros.messages import is_zero_twist

    node, mock = system()
    with Peer("calibrate_cancel_client", spin_timeout=0.02) as peer:
        states = peer.record(ContactState, f"{NODE}/state", reliable_qos(100))
        twists = peer.record(TwistStamped, "/pr2/l_arm_twist", reliable_qos(100))
        wait_for(lambda: any(abs(m.y_e - 0.1) < 0.01 for _, m in list(states)) or None, 60,
                 "~/state of samples from the mock in lock-step")
        names = ["estimator.theta_0", "estimator.ks_initial", "sensor.tool_mass", "sensor.tool_com"]
        before = get_params(peer, names)
        run = send_goal(peer.action_client(Calibrate, f"{NODE}/calibrate"), Calibrate.Goal(), timeout=30)
        assert run.accepted
        # Turning the hand in free space: the twist is not zero.
        wait_for(lambda: any(not is_zero_twist(m) for _, m in list(twists)) or None, 120,
                 "the calibration's first non-zero twist")
        cancel = run.cancel(timeout=30)
        assert len(cancel.goals_canceling) == 1
        res = run.result(timeout=60)
        assert res.status == GoalStatus.STATUS_CANCELED, res.result.message
        assert not res.result.success and "nothing changed" in res.result.message
        # Every twist stamped after the cancel's: zero (the cancel commands zero at once).
        t_end = max(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in list(states))
        later = wait_for(lambda: [m for _, m in list(twists)
                                  if m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 > t_end + 0.01] or None,
                         60, "twists after the cancel")
        assert all(is_zero_twist(m) for m in later), later[:3]
        assert get_params(peer, names) == before
