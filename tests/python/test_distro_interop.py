"""The node binary against plain rclpy of whichever ROS 2 distro runs this file.

Run by each venv of scripts/setup_venv.sh: Kilted (.venv, in the normal
pytest run) and Jazzy (.venv-jazzy, a step of scripts/test.sh):

    .venv/bin/python -m pytest tests/python/test_distro_interop.py
    .venv-jazzy/bin/python -m pytest tests/python/test_distro_interop.py

One test, a few seconds: the node (conftest.py's node_binary) on a private
ROS_DOMAIN_ID with discovery on loopback, and an rclpy node of this venv
(rclpy directly, not cp_ros.peer, so that what is exercised is that distro's
client library) that feeds it a wrench and the two poses and checks
  * the node is in this rclpy's graph (ros_discovery_info);
  * ~/state (compliant_pivot_msgs/ContactState) arrives, formed from the fed
    inputs;
  * a ~/manipulate goal is answered: not in contact and no approach asked, it
    is refused, and the node logs why (were it accepted, it must end with a
    result);
  * set_parameters on ~/set_parameters succeeds for a runtime parameter and
    fails, with the reason, for a read-only one;
  * /parameter_events carries the change.
"""

import os
import threading
import time
from importlib import metadata

import pytest

import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from compliant_pivot_msgs.action import Manipulate
from compliant_pivot_msgs.msg import ContactState
from tf2_msgs.msg import TFMessage  # noqa: F401  (the shim imports with this distro too)

from cp_ros.process import start_node

NS = "/distro"
PRIV = f"{NS}/compliant_pivot"
# Input timeouts for a Python feeder on a loaded 2-core machine (as test_node.py).
PARAMS = ["timeouts.wrench:=0.15", "timeouts.ee_pose:=0.25", "timeouts.surface_pose:=0.6"]
RUNTIME = ("controller.regulation_gains", [1.0, 1.0, 0.7], [2.0, 1.0, 0.7])  # name, default, new
READ_ONLY = ("frames.base", "odom")
TOOL_Q_YW = (1.0, 0.0)  # the tool frame turned by pi about y: theta_e = 0
FEED_HZ = 100.0


def distro():
    """The distro of this venv's rclpy: its wheel's name (ros-jazzy-rclpy), else kilted."""
    try:
        metadata.version("ros-jazzy-rclpy")
        return "jazzy"
    except metadata.PackageNotFoundError:
        return "kilted"


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


def wait_future(future, timeout, what):
    wait_for(future.done, timeout, what)
    return future.result()


class Client:
    """An rclpy node in its own context on ``domain``, spun by a thread, that
    feeds the node flat-table inputs and records its ~/state and /parameter_events."""

    def __init__(self, domain):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("distro_interop", context=self.context)
        self.lock = threading.Lock()
        self.states, self.events = [], []
        reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
        best_effort = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                 reliability=ReliabilityPolicy.BEST_EFFORT)
        n = self.node
        n.create_subscription(ContactState, f"{PRIV}/state", self._keep(self.states), reliable)
        n.create_subscription(ParameterEvent, "/parameter_events", self._keep(self.events), reliable)
        self.pub_w = n.create_publisher(WrenchStamped, f"{PRIV}/wrench", best_effort)
        self.pub_e = n.create_publisher(PoseStamped, f"{PRIV}/ee_pose", best_effort)
        self.pub_s = n.create_publisher(PoseStamped, f"{PRIV}/surface_pose", best_effort)
        self.get_params = n.create_client(GetParameters, f"{PRIV}/get_parameters")
        self.set_params = n.create_client(SetParameters, f"{PRIV}/set_parameters")
        self.action = ActionClient(n, Manipulate, f"{PRIV}/manipulate")
        n.create_timer(1.0 / FEED_HZ, self._feed)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _keep(self, store):
        def callback(msg):
            with self.lock:
                store.append(msg)
        return callback

    def _spin(self):
        while not self.done.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.02)

    def _pose(self, stamp, z, q_yw=(0.0, 1.0)):
        p = PoseStamped()
        p.header.stamp, p.header.frame_id = stamp, "base_link"
        p.pose.position.x, p.pose.position.z = 0.6, z
        p.pose.orientation.y, p.pose.orientation.w = q_yw
        return p

    def _feed(self):
        """Free air (a zero wrench), the tool 0.15 m above a flat table."""
        stamp = self.node.get_clock().now().to_msg()
        w = WrenchStamped()
        w.header.stamp, w.header.frame_id = stamp, "l_force_torque_link"
        self.pub_w.publish(w)
        self.pub_e.publish(self._pose(stamp, 0.9, TOOL_Q_YW))
        self.pub_s.publish(self._pose(stamp, 0.75))

    def call(self, client, request, timeout=10.0):
        assert client.wait_for_service(timeout_sec=timeout), f"service {client.srv_name}"
        return wait_future(client.call_async(request), timeout, f"a reply of {client.srv_name}")

    def get(self, name):
        return self.call(self.get_params, GetParameters.Request(names=[name])).values[0]

    def set(self, name, value):
        p = Parameter(name=name)
        if isinstance(value, list):
            p.value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=value)
        else:
            p.value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        return self.call(self.set_params, SetParameters.Request(parameters=[p])).results[0]

    def close(self):
        self.done.set()
        self.thread.join(timeout=2)
        self.action.destroy()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def system(node_binary, ros_domain):
    # As a user of that distro runs it: ROS_DISTRO set (as a sourced setup file
    # sets it; ros2-client only logs whether it matches its build).
    node = start_node(node_binary, ["-r", f"__ns:={NS}"], PARAMS, env={**os.environ, "ROS_DISTRO": distro()})
    client = Client(ros_domain)
    yield node, client
    client.close()
    node.stop()
    print(f"--- node output (rc={node.returncode}) ---\n{node.output()[-5000:]}")


def test_node_with_this_distros_rclpy(system):
    node, c = system
    print(f"ROS 2 {distro()}: rclpy {metadata.version('ros-rclpy')}")

    # The graph (ros_discovery_info, whose Gid layout is distro-specific): the node is listed.
    wait_for(lambda: ("compliant_pivot", NS) in c.node.get_node_names_and_namespaces(), 15,
             f"{PRIV} in this rclpy's graph")

    # ~/state, formed from what this distro's publishers sent (y_e: the tool's
    # height above the table).
    state = wait_for(lambda: next((s for s in list(c.states) if abs(s.y_e - 0.15) < 1e-6), None), 15,
                     f"a {PRIV}/state formed from the fed wrench and poses")
    assert len(state.covariance) == 16 and len(state.command) == 3

    # ~/manipulate: not in contact and no approach asked.
    assert c.action.wait_for_server(timeout_sec=10), f"the {PRIV}/manipulate action server"
    goal = Manipulate.Goal(mode=Manipulate.Goal.MODE_REGULATE, approach=False, x_d=0.0, theta_d=0.3,
                           f_d=-1.25, duration=1.0)
    handle = wait_future(c.action.send_goal_async(goal), 10, "the goal's answer")
    if handle.accepted:
        result = wait_future(handle.get_result_async(), 10, "the goal's result").result
        assert result.message, "an accepted goal's result carries a message"
    else:
        wait_for(lambda: "rejected:" in node.output(), 5, "the refusal's reason in the node's log")

    # Parameters: a runtime one set (and announced), a read-only one refused.
    name, default, new = RUNTIME
    assert list(c.get(name).double_array_value) == default
    t_set = len(c.events)
    r = c.set(name, new)
    assert r.successful, r.reason
    assert list(c.get(name).double_array_value) == new
    event = wait_for(lambda: next((e for e in list(c.events)[t_set:] if e.node == PRIV
                                   and any(p.name == name for p in e.changed_parameters)), None), 5,
                     f"{name} on /parameter_events")
    changed = next(p for p in event.changed_parameters if p.name == name)
    assert list(changed.value.double_array_value) == new

    name, value = READ_ONLY
    r = c.set(name, value)
    assert not r.successful and "read-only" in r.reason, r.reason
    assert c.get(name).string_value == "base_link"
