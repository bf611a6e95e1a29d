"""Integration tests of the compliant_pivot node binary against a real rclpy peer.

Run with the venv of scripts/setup_venv.sh:

    .venv/bin/python -m pytest tests/python/test_node.py

The node binary is conftest.py's node_binary (`cargo build --bin
compliant_pivot`, a no-op when up to date); set COMPLIANT_PIVOT_BIN to test
another binary (e.g. target/release/compliant_pivot) without building.
Without rclpy and the interfaces the module is skipped (failed under CI).
Every test runs the real binary and an rclpy peer on a private random
ROS_DOMAIN_ID with discovery on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST);
the peer plays a simple robot: a wrench (free air, zero force), an
end-effector pose above a flat table and the table's pose, at fixed rates.
Waits are for matching and for messages, with deadlines; no fixed sleeps
beyond small margins.
"""

import os
import signal
import subprocess
import tempfile
import threading
import time

import pytest

from rclpy.qos import QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import PoseStamped, TransformStamped, TwistStamped, WrenchStamped
from geometry_msgs.msg import PoseWithCovarianceStamped
from diagnostic_msgs.msg import DiagnosticArray
from visualization_msgs.msg import MarkerArray
from rcl_interfaces.msg import Log, Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from std_srvs.srv import Trigger
from action_msgs.msg import GoalStatus
from compliant_pivot_msgs.action import Manipulate
from compliant_pivot_msgs.msg import ContactState
from tf2_msgs.msg import TFMessage

from cp_ros.messages import assert_finite, is_zero_twist as is_zero, stamp_ns, twist_values
from cp_ros.peer import Peer, latched_qos, manipulate_goal, reliable_qos, send_goal, sensor_qos, wait_for
from cp_ros.process import start_node

# Timeouts the node runs with in these tests (a loaded 2-core machine and a
# Python feeder: the defaults 50/100/500 ms are tighter than the feeder's jitter).
TIMEOUTS = {"wrench": 0.15, "ee_pose": 0.25, "surface_pose": 0.6}
MARGIN = 0.2  # transport + Python scheduling allowance on top of a timeout

APPROACH_GOAL = dict(mode=0, approach=True, x_d=0.0, theta_d=0.3, f_d=-1.25, duration=10.0)


def start(binary, ros_args=(), own_args=(), timeouts=True):
    """The node binary, with the test timeouts unless ``timeouts`` is false."""
    params = [f"timeouts.{k}:={v}" for k, v in TIMEOUTS.items()] if timeouts else []
    return start_node(binary, ros_args, params, own_args)



# The fed tool frame, a real gripper's: turned by pi about y, so that its x
# points along -t (at the object's tip) and its -x, the default
# end_effector.angle_axis, along t: theta_e = 0. Quaternion (y, w).
TOOL_Q_YW = (1.0, 0.0)

class TestPeer(Peer):
    """The rclpy side: a simple robot feeding the node, and a recorder of its outputs."""

    __test__ = False  # not a test class

    def __init__(self, domain, ns="/test", node="compliant_pivot", wrench_topic=None, tf=False):
        super().__init__("test_peer", domain)
        self.ns, self.name = ns, node
        self.priv = f"{ns.rstrip('/')}/{node}"
        outputs = reliable_qos(200)
        self.twists = self.record(TwistStamped, f"{self.priv}/cmd_twist", outputs)
        self.states = self.record(ContactState, f"{self.priv}/state", outputs)
        self.object_poses = self.record(PoseWithCovarianceStamped, f"{self.priv}/object_pose", outputs)
        self.contact_wrenches = self.record(WrenchStamped, f"{self.priv}/contact_wrench", outputs)
        self.markers = self.record(MarkerArray, f"{self.priv}/markers", outputs)
        self.diagnostics = self.record(DiagnosticArray, "/diagnostics", outputs)
        self.logs = self.record(Log, "/rosout", QoSProfile(depth=100))
        n = self.node
        self.pub_w = n.create_publisher(WrenchStamped, wrench_topic or f"{self.priv}/wrench", sensor_qos())
        self.tf = tf
        if tf:
            self.pub_tf = n.create_publisher(TFMessage, "/tf", QoSProfile(depth=100))
            self.pub_tf_static = n.create_publisher(TFMessage, "/tf_static", latched_qos(10))
        else:
            self.pub_e = n.create_publisher(PoseStamped, f"{self.priv}/ee_pose", sensor_qos())
            self.pub_s = n.create_publisher(PoseStamped, f"{self.priv}/surface_pose", sensor_qos())
        self.action = self.action_client(Manipulate, f"{self.priv}/manipulate")
        # What the feeder publishes.
        self.feed = {"wrench": True, "ee": True, "surface": True}
        self.nan = False
        self.feeder = None
        self.feeding = threading.Event()

    # --- feeding -------------------------------------------------------------------------

    def start_feeding(self, wrench_hz=500.0, pose_hz=100.0):
        self.last_fed = {}
        # The stamp of the last message of each input: the node's twists carry
        # stamps, which do not depend on when this process gets to read them.
        self.last_fed_stamp = {}
        self.feeding.set()
        self.feeder = threading.Thread(target=self._feed, args=(wrench_hz, pose_hz), daemon=True)
        self.feeder.start()

    def _feed(self, wrench_hz, pose_hz):
        period = 1.0 / wrench_hz
        every = max(1, int(round(wrench_hz / pose_hz)))
        i = 0
        t_next = time.monotonic()
        if self.tf:
            s = TransformStamped()
            s.header.stamp = self.node.get_clock().now().to_msg()
            s.header.frame_id, s.child_frame_id = "base_link", "table_tag"
            s.transform.translation.x, s.transform.translation.z = 0.6, 0.75
            s.transform.rotation.w = 1.0
            self.pub_tf_static.publish(TFMessage(transforms=[s]))
        while self.feeding.is_set():
            now_msg = self.node.get_clock().now().to_msg()
            if self.feed["wrench"]:
                w = WrenchStamped()
                w.header.stamp = now_msg
                w.header.frame_id = "l_force_torque_link"
                w.wrench.force.z = float("nan") if self.nan else 0.0
                self.pub_w.publish(w)
                self.last_fed["wrench"] = time.monotonic()
                self.last_fed_stamp["wrench"] = now_msg
            if i % every == 0:
                if self.tf:
                    if self.feed["ee"]:
                        e = TransformStamped()
                        e.header.stamp = now_msg
                        e.header.frame_id, e.child_frame_id = "base_link", "l_gripper_tool_frame"
                        e.transform.translation.x, e.transform.translation.z = 0.6, 0.9
                        e.transform.rotation.y, e.transform.rotation.w = TOOL_Q_YW
                        self.pub_tf.publish(TFMessage(transforms=[e]))
                        self.last_fed["ee"] = time.monotonic()
                else:
                    if self.feed["ee"]:
                        self.pub_e.publish(self._pose(now_msg, 0.9, TOOL_Q_YW))
                        self.last_fed["ee"] = time.monotonic()
                        self.last_fed_stamp["ee"] = now_msg
                    if self.feed["surface"]:
                        self.pub_s.publish(self._pose(now_msg, 0.75))
                        self.last_fed["surface"] = time.monotonic()
                        self.last_fed_stamp["surface"] = now_msg
            i += 1
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                t_next = time.monotonic()

    @staticmethod
    def _pose(stamp, z, q_yw=(0.0, 1.0)):
        p = PoseStamped()
        p.header.stamp = stamp
        p.header.frame_id = "base_link"
        p.pose.position.x, p.pose.position.z = 0.6, z
        p.pose.orientation.y, p.pose.orientation.w = q_yw
        return p

    # --- graph and outputs ---------------------------------------------------------------

    def wait_node(self, timeout=15.0):
        super().wait_node(self.name, self.ns, timeout)

    def wait_matched(self, timeout=15.0):
        """The node publishes to us, hears our publishers and, while we feed it,
        forms samples (the grasp point height y_e on ~/state is that of the
        fed poses: 0.15 m above the table)."""
        wait_for(lambda: self.twists, timeout, "a first twist from the node")
        pubs = [self.pub_w] + ([self.pub_tf] if self.tf else [self.pub_e, self.pub_s])
        super().wait_matched(*pubs, timeout=timeout, what="the node's subscriptions")
        if self.feeder:
            wait_for(lambda: self.states and abs(self.states[-1][1].y_e - 0.15) < 1e-6, timeout,
                     "samples formed from the fed wrench and poses")

    def twists_since(self, t):
        return self.since(self.twists, t)

    def wait_nonzero_twist(self, timeout=5.0):
        t0 = time.monotonic()
        return wait_for(lambda: next((m for ts, m in self.twists_since(t0) if not is_zero(m)), None), timeout,
                        "a non-zero twist")

    def send_goal(self, timeout=10.0, **fields):
        """A goal (the approach goal, with ``fields`` changed): a cp_ros GoalRun."""
        return send_goal(self.action, manipulate_goal(**{**APPROACH_GOAL, **fields}), timeout)

    def close(self):
        self.feeding.clear()
        if self.feeder:
            self.feeder.join(timeout=2)
        super().close()


@pytest.fixture
def system(node_binary, ros_domain):
    """Start (node, peer) with the given options; stop both at the end."""
    started = []

    def start_system(ros_args=("-r", "__ns:=/test"), peer_kw=None, feed=True, **node_kw):
        peer = TestPeer(ros_domain, **(peer_kw or {}))
        node = start(node_binary, ros_args=ros_args, **node_kw)
        started.append((node, peer))
        if feed:
            peer.start_feeding()
        return node, peer

    yield start_system
    for node, peer in started:
        node.stop()
        peer.close()
        # Captured; pytest shows it for a failing test.
        print(f"--- node output (rc={node.returncode}) ---\n{node.output()[-5000:]}")


# --- the tests ----------------------------------------------------------------------------

EXPECTED_TOPICS = {
    "cmd_twist": "geometry_msgs/msg/TwistStamped",
    "object_pose": "geometry_msgs/msg/PoseWithCovarianceStamped",
    "contact_wrench": "geometry_msgs/msg/WrenchStamped",
    "state": "compliant_pivot_msgs/msg/ContactState",
    "markers": "visualization_msgs/msg/MarkerArray",
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "ee_pose": "geometry_msgs/msg/PoseStamped",
    "surface_pose": "geometry_msgs/msg/PoseStamped",
    "manipulate/_action/feedback": "compliant_pivot_msgs/action/Manipulate_FeedbackMessage",
    "manipulate/_action/status": "action_msgs/msg/GoalStatusArray",
    "calibrate/_action/feedback": "compliant_pivot_msgs/action/Calibrate_FeedbackMessage",
    "calibrate/_action/status": "action_msgs/msg/GoalStatusArray",
}
EXPECTED_SERVICES = {
    "tare": "std_srvs/srv/Trigger",
    "stop": "std_srvs/srv/Trigger",
    "manipulate/_action/send_goal": "compliant_pivot_msgs/action/Manipulate_SendGoal",
    "manipulate/_action/cancel_goal": "action_msgs/srv/CancelGoal",
    "manipulate/_action/get_result": "compliant_pivot_msgs/action/Manipulate_GetResult",
    "calibrate/_action/send_goal": "compliant_pivot_msgs/action/Calibrate_SendGoal",
    "calibrate/_action/cancel_goal": "action_msgs/srv/CancelGoal",
    "calibrate/_action/get_result": "compliant_pivot_msgs/action/Calibrate_GetResult",
    "get_parameters": "rcl_interfaces/srv/GetParameters",
    "get_parameter_types": "rcl_interfaces/srv/GetParameterTypes",
    "set_parameters": "rcl_interfaces/srv/SetParameters",
    "set_parameters_atomically": "rcl_interfaces/srv/SetParametersAtomically",
    "list_parameters": "rcl_interfaces/srv/ListParameters",
    "describe_parameters": "rcl_interfaces/srv/DescribeParameters",
}


def test_graph_shows_the_contract(system):
    node, peer = system()
    peer.wait_node()
    priv = peer.priv

    def complete():
        topics = dict(peer.node.get_topic_names_and_types())
        services = dict(peer.node.get_service_names_and_types())
        t_ok = all(v in topics.get(f"{priv}/{k}", []) for k, v in EXPECTED_TOPICS.items())
        s_ok = all(v in services.get(f"{priv}/{k}", []) for k, v in EXPECTED_SERVICES.items())
        d_ok = "diagnostic_msgs/msg/DiagnosticArray" in topics.get("/diagnostics", [])
        return (t_ok and s_ok and d_ok), topics, services

    try:
        wait_for(lambda: complete()[0], 10, "every contract topic and service")
    except AssertionError:
        _, topics, services = complete()
        raise AssertionError(f"topics {topics}\nservices {services}")
    # QoS: sensor inputs best effort, outputs reliable, depth 10.
    # (The peer's own endpoints list some topics too: wait for the node's.)
    node_subs = wait_for(lambda: [s for s in peer.node.get_subscriptions_info_by_topic(f"{priv}/wrench")
                                  if s.node_name == "compliant_pivot"], 10, "the node's reader on ~/wrench")
    assert node_subs[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    pubs = wait_for(lambda: [p for p in peer.node.get_publishers_info_by_topic(f"{priv}/cmd_twist")
                             if p.node_name == "compliant_pivot"], 10, "the node's writer on ~/cmd_twist")
    assert pubs[0].qos_profile.reliability == ReliabilityPolicy.RELIABLE
    # Outputs flow: state, object pose, contact wrench, markers, diagnostics, rosout.
    peer.wait_matched()
    wait_for(lambda: peer.states and peer.object_poses and peer.contact_wrenches and peer.markers, 10,
             "state, object_pose, contact_wrench and markers")
    diag = wait_for(lambda: peer.diagnostics, 5, "/diagnostics")[-1][1]
    names = [s.name for s in diag.status]
    assert f"{priv}: inputs" in names and f"{priv}: estimator" in names and f"{priv}: controller" in names, names
    wait_for(lambda: any(m.name.endswith("compliant_pivot") for _, m in peer.logs), 10, "a /rosout message from the node")
    # Stamps: a twist carries the stamp of the wrench it came from (the feeder's clock).
    _, t = peer.twists[-1]
    assert abs(stamp_ns(t) / 1e9 - time.time()) < 5
    assert t.header.frame_id == "base_link"


def test_goal_feedback_and_cancel(system):
    node, peer = system()
    peer.wait_matched()
    # Not in contact and no approach asked: rejected, with the reason in the log.
    run = peer.send_goal(approach=False)
    assert not run.accepted
    wait_for(lambda: "not in contact and approach not asked" in node.output(), 5, "the rejection reason in the log")
    # An approach: accepted, the arm moves down the surface normal, feedback at ~50 Hz.
    run = peer.send_goal()
    assert run.accepted
    feedback = run.feedback
    moving = peer.wait_nonzero_twist()
    assert moving.twist.linear.z < 0, twist_values(moving)
    wait_for(lambda: len(feedback) >= 10, 5, "feedback")
    assert feedback[-1][1].feedback.state.mode == ContactState.MODE_APPROACH
    # The feedback's 50 Hz is the node's clock's: by wall clock it depends on
    # the machine's load, so only its count is asserted here (the rates are
    # a benchmark's, not a test's).
    assert len(feedback) >= 10, len(feedback)
    # One goal at a time across both actions: a calibration is refused now.
    from compliant_pivot_msgs.action import Calibrate
    cal = send_goal(peer.action_client(Calibrate, f"{peer.priv}/calibrate"), Calibrate.Goal(), 10)
    assert not cal.accepted
    wait_for(lambda: "rejected: a goal is active" in node.output(), 5, "the calibration's rejection in the log")
    # Cancel: zero twist at once, result CANCELED.
    t_cancel = time.monotonic()
    assert len(run.cancel(timeout=5).goals_canceling) == 1
    zero = wait_for(lambda: next((ts for ts, m in peer.twists_since(t_cancel) if is_zero(m)), None), 2,
                    "a zero twist after cancel")
    assert zero - t_cancel < 0.5
    res = run.result()
    assert res.status == GoalStatus.STATUS_CANCELED
    assert not res.result.success
    time.sleep(0.1)
    late = peer.twists_since(zero + 0.05)
    assert late and all(is_zero(m) for _, m in late), "non-zero twist after the cancel"


# A tare of a fixed 2 s of stamps: the default's lengthening with the
# sensor's rate and colour is the core's to test (core/tests/engine_api.rs).
TARE_2S = ("-r", "__ns:=/test", "-p", "sensor.tare_time:=2.0", "-p", "sensor.tare_samples:=0.0")


def test_stop_and_tare_services(system):
    node, peer = system(ros_args=TARE_2S)
    peer.wait_matched()
    # The reply comes when the tare has ended (sensor.tare_time, 2 s of
    # stamps), saying what it removed and measured.
    r = peer.call(Trigger, f"{peer.priv}/tare", Trigger.Request(), timeout=15)
    assert r.success, r.message
    assert r.message.startswith("tared: bias force"), r.message
    run = peer.send_goal()
    assert run.accepted
    peer.wait_nonzero_twist()
    t_stop = time.monotonic()
    r = peer.call(Trigger, f"{peer.priv}/stop", Trigger.Request())
    assert r.success
    wait_for(lambda: any(is_zero(m) for _, m in peer.twists_since(t_stop)), 2, "a zero twist after ~/stop")
    res = run.result()
    assert res.status == GoalStatus.STATUS_ABORTED
    time.sleep(0.1)
    assert all(is_zero(m) for _, m in peer.twists_since(time.monotonic() - 0.05))


def test_tare_answers_at_its_end_sets_the_noise_and_writes_the_noise_file(system, node_binary):
    import yaml
    from rcl_interfaces.msg import ParameterEvent
    names = ["sensor.noise_covariance", "sensor.noise_correlation_time"]
    with tempfile.TemporaryDirectory(prefix="cp_noise_") as tmp:
        path = os.path.join(tmp, "noise.yaml")
        node, peer = system(ros_args=TARE_2S, own_args=("--noise-file", path))
        events = peer.record(ParameterEvent, "/parameter_events", reliable_qos(100))
        peer.wait_matched()
        wait_for(lambda: peer.diagnostics or None, 10, "diagnostics")
        t0 = time.monotonic()
        r = peer.call(Trigger, f"{peer.priv}/tare", Trigger.Request(), timeout=15)
        waited = time.monotonic() - t0
        assert r.success, r.message
        # Answered at the tare's end: sensor.tare_time (2 s) of wrench stamps.
        assert waited > 1.5, f"answered after {waited:.2f} s"
        for part in ("tared: bias force", "N m; noise std force", "correlation time", "ms;", "outliers rejected"):
            assert part in r.message, r.message
        # The same line in the log.
        wait_for(lambda: [m for _, m in peer.logs if m.msg == r.message and m.level == Log.INFO] or None, 5,
                 "the tare's INFO line on /rosout")
        # The two parameters it set, announced as changed.
        ev = wait_for(lambda: next((e for _, e in events if e.node == peer.priv
                                    and {p.name for p in e.changed_parameters} == set(names)), None), 5,
                      "the tare's parameters on /parameter_events")
        announced = {p.name: list(p.value.double_array_value) for p in ev.changed_parameters}
        # get_parameters serves the engine's new values.
        got = peer.call(GetParameters, f"{peer.priv}/get_parameters", GetParameters.Request(names=names)).values
        served = {n: list(v.double_array_value) for n, v in zip(names, got)}
        assert served == announced
        assert len(served[names[0]]) == 36 and len(served[names[1]]) == 6
        # The file: ros2 param dump's layout, the same values, no temporary left.
        wait_for(lambda: os.path.exists(path) or None, 5, "the noise file")
        assert not os.path.exists(path + ".tmp")
        doc = yaml.safe_load(open(path))  # PyYAML, as `ros2 param load` reads it
        sensor = doc[peer.priv]["ros__parameters"]["sensor"]
        assert {f"sensor.{k}": v for k, v in sensor.items()} == served
        assert all(isinstance(x, float) for v in sensor.values() for x in v)
        # The node's own loader takes it back for this node.
        p = subprocess.run([node_binary, "--check-params", path, "--ros-args", "-r", "__ns:=/test"],
                           capture_output=True, text=True, timeout=20)
        assert p.returncode == 0 and "2 parameters set" in p.stdout, p.stdout + p.stderr
        # /diagnostics reports the tare's noise.
        def tare_diag():
            for _, d in list(peer.diagnostics):
                for st in d.status:
                    if st.name.endswith(": estimator"):
                        kv = {v.key: v.value for v in st.values}
                        if kv.get("last tare") == "measured":
                            return kv
            return None
        kv = wait_for(tare_diag, 5, "the tare's noise on /diagnostics")
        assert "tare noise std force [N]" in kv and "noise scale wrench" in kv, kv


@pytest.mark.parametrize("which", ["wrench", "ee", "surface"])
def test_stale_input_gives_zero_twist(system, which):
    node, peer = system()
    peer.wait_matched()
    run = peer.send_goal()
    assert run.accepted
    peer.wait_nonzero_twist()
    timeout = TIMEOUTS[{"wrench": "wrench", "ee": "ee_pose", "surface": "surface_pose"}[which]]
    peer.feed[which] = False
    time.sleep(0.05)
    # By stamps, not by when this process read the twists: under load its
    # executor can hand over twists published before the input stopped late.
    t = peer.last_fed_stamp[which]
    s_last = t.sec * 1_000_000_000 + t.nanosec
    after = lambda: [m for _, m in list(peer.twists) if stamp_ns(m) > s_last]
    zero = wait_for(lambda: next((stamp_ns(m) for m in after() if is_zero(m)), None),
                    timeout + 2, "a zero twist after the input stopped")
    assert (zero - s_last) / 1e9 < timeout + MARGIN, \
        f"zero twist {(zero - s_last) / 1e9:.3f} s after the last {which} (timeout {timeout})"
    time.sleep(0.1)
    late = [m for m in after() if stamp_ns(m) > zero + 50_000_000]
    assert all(is_zero(m) for m in late), "a non-zero twist after the fault"
    res = run.result()
    assert res.status == GoalStatus.STATUS_ABORTED
    assert "stale" in res.result.message
    # The state reports the fault.
    wait_for(lambda: peer.states and peer.states[-1][1].mode == ContactState.MODE_FAULT, 3, "mode FAULT on ~/state")
    assert "stale" in peer.states[-1][1].fault
    # Input back: the fault clears, a new goal is accepted.
    peer.feed[which] = True
    wait_for(lambda: peer.states[-1][1].mode == ContactState.MODE_IDLE, 3, "mode IDLE again")
    run = peer.send_goal()
    assert run.accepted


def test_nan_wrench_gives_no_nan_and_zero_twist(system):
    node, peer = system()
    peer.wait_matched()
    run = peer.send_goal()
    assert run.accepted
    peer.wait_nonzero_twist()
    t0 = time.monotonic()
    peer.nan = True
    zero = wait_for(lambda: next((ts for ts, m in peer.twists_since(t0) if is_zero(m)), None), 2, "a zero twist")
    time.sleep(0.5)
    assert all(is_zero(m) for _, m in peer.twists_since(zero + 0.02))
    outputs = {topic: [m for _, m in peer.since(store, t0)] for topic, store in (
        ("~/cmd_twist", peer.twists), ("~/state", peer.states), ("~/object_pose", peer.object_poses),
        ("~/contact_wrench", peer.contact_wrenches), ("~/markers", peer.markers))}
    states = outputs["~/state"]
    assert states and outputs["~/object_pose"] and outputs["~/contact_wrench"] and outputs["~/markers"]
    # Every floating-point field of every message (arrays and nested messages too).
    for topic, messages in outputs.items():
        assert_finite(messages, topic)
    assert states[-1].mode == ContactState.MODE_FAULT
    assert run.result().status == GoalStatus.STATUS_ABORTED


def test_sigint_final_zero_twist_exit_0_and_gone(system):
    node, peer = system()
    peer.wait_node()
    peer.wait_matched()
    run = peer.send_goal()
    assert run.accepted
    peer.wait_nonzero_twist()
    peer.feed.update(wrench=True, ee=True, surface=True)
    t_sig = time.monotonic()
    node.proc.send_signal(signal.SIGINT)
    rc = node.proc.wait(timeout=5)
    assert rc == 0, node.output()[-3000:]
    time.sleep(0.2)
    after = peer.twists_since(t_sig)
    assert after, "no twist after SIGINT"
    assert is_zero(after[-1][1]), f"last twist {twist_values(after[-1][1])}"
    wait_for(lambda: (peer.name, peer.ns) not in peer.node.get_node_names_and_namespaces(), 5,
             "the node to leave the graph")


def param_value(v):
    return {ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(v.double_array_value),
            ParameterType.PARAMETER_DOUBLE: lambda: v.double_value,
            ParameterType.PARAMETER_STRING: lambda: v.string_value,
            ParameterType.PARAMETER_BOOL: lambda: v.bool_value,
            ParameterType.PARAMETER_INTEGER: lambda: v.integer_value}.get(v.type, lambda: None)()


def test_runtime_parameters_validated(system):
    node, peer = system(feed=False)
    priv = peer.priv

    def get(name):
        r = peer.call(GetParameters, f"{priv}/get_parameters", GetParameters.Request(names=[name]))
        return param_value(r.values[0])

    def set_(name, value):
        p = Parameter(name=name)
        if isinstance(value, list):
            p.value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=value)
        elif isinstance(value, str):
            p.value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        else:
            p.value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        return peer.call(SetParameters, f"{priv}/set_parameters", SetParameters.Request(parameters=[p])).results[0]

    assert get("controller.regulation_gains") == [1.0, 1.0, 0.7]
    r = set_("controller.regulation_gains", [-1.0, 1.0, 0.7])
    assert not r.successful and "controller.regulation_gains" in r.reason, r.reason
    assert get("controller.regulation_gains") == [1.0, 1.0, 0.7]
    r = set_("controller.regulation_gains", [2.0, 1.0, 0.7])
    assert r.successful, r.reason
    assert get("controller.regulation_gains") == [2.0, 1.0, 0.7]
    r = set_("frames.base", "odom")
    assert not r.successful and "read-only" in r.reason
    assert get("frames.base") == "base_link"
    assert get("timeouts.wrench") == TIMEOUTS["wrench"]  # the -p override
    # With a prefix: the reply of an unfiltered list (all ~60 names, 1.6 kB) is
    # fragmented, and RustDDS 0.15.1 writes fragmented replies malformed (see README).
    names = peer.call(ListParameters, f"{priv}/list_parameters",
                      ListParameters.Request(prefixes=["controller"])).result.names
    assert "controller.regulation_gains" in names and all(n.startswith("controller.") for n in names)
    d = peer.call(DescribeParameters, f"{priv}/describe_parameters",
                  DescribeParameters.Request(names=["frames.base", "controller.regulation_gains"])).descriptors
    assert d[0].read_only and not d[1].read_only and d[1].description


def test_remap_and_namespace(system):
    node, peer = system(ros_args=("-r", "__ns:=/left_arm", "-r", "~/wrench:=/ft"),
                        peer_kw=dict(ns="/left_arm", wrench_topic="/ft"))
    peer.wait_node()
    # The peer's own /ft publisher lists the topic too: wait for the node's reader on it.
    wait_for(lambda: [s for s in peer.node.get_subscriptions_info_by_topic("/ft") if s.node_name == "compliant_pivot"],
             10, "the node's subscription on /ft")
    subs = [s for s in peer.node.get_subscriptions_info_by_topic("/ft") if s.node_name == "compliant_pivot"]
    assert subs and subs[0].node_namespace == "/left_arm"
    assert not [s for s in peer.node.get_subscriptions_info_by_topic("/left_arm/compliant_pivot/wrench")
                if s.node_name == "compliant_pivot"]
    peer.wait_matched()
    # The wrench on /ft drives the node: a goal is accepted (inputs fresh) and it moves.
    run = peer.send_goal()
    assert run.accepted
    peer.wait_nonzero_twist()


def test_node_rename(system):
    node, peer = system(ros_args=("-r", "__ns:=/x", "-r", "__node:=cp2"), peer_kw=dict(ns="/x", node="cp2"))
    peer.wait_node()
    peer.wait_matched()
    assert peer.twists[-1][1].header.frame_id == "base_link"


def test_poses_from_tf(system):
    node, peer = system(ros_args=("-r", "__ns:=/test", "-p", "pose_source:=tf"), peer_kw=dict(tf=True))
    peer.wait_matched()
    # /tf_static is transient local: it reaches the node once the readers match.
    run = wait_for(lambda: (lambda r: r if r.accepted else None)(peer.send_goal()), 10,
                   "a goal accepted with poses from TF", step=0.3)
    peer.wait_nonzero_twist()
    # The end-effector transform stops: stale after timeouts.ee_pose, zero twist.
    peer.feed["ee"] = False
    time.sleep(0.05)
    t_last = peer.last_fed["ee"]
    zero = wait_for(lambda: next((ts for ts, m in peer.twists_since(t_last) if is_zero(m)), None), 3,
                    "a zero twist after the TF stopped")
    assert zero - t_last < TIMEOUTS["ee_pose"] + MARGIN
    assert run.result().status == GoalStatus.STATUS_ABORTED


def test_unfiltered_parameter_list(system):
    """`ros2 param list`: a reply of several datagrams (needs vendor/rustdds's fix)."""
    node, peer = system(feed=False)
    r = peer.call(ListParameters, f"{peer.priv}/list_parameters", ListParameters.Request(), timeout=3)
    assert "controller.regulation_gains" in r.result.names and "use_sim_time" in r.result.names
