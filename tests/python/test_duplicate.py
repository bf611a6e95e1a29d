"""One node per name: the node refuses to start next to another node of the
same fully qualified name (src/ros/graph.rs), and starts next to one of the same
name in another namespace.

Run with the venv of scripts/setup_venv.sh:

    .venv/bin/python -m pytest tests/python/test_duplicate.py

Real DDS on a private ROS_DOMAIN_ID per test (conftest's ros_domain), the
node binary (conftest's node_binary) and rclpy peers (cp_ros).  The start-up
check waits about 2 s (longer while a discovered peer's node list is on its
way); the deadlines here are generous multiples of that, for a loaded
2-core machine, and nothing asserts a duration.
"""

import os
import subprocess
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import TwistStamped
from std_srvs.srv import Trigger

from cp_ros.peer import Peer, reliable_qos, wait_for
from cp_ros.process import node_argv, start_node

NAME = "compliant_pivot"
REFUSAL = "another node named {fqn} is already running"
# A refused start: the graph check (2 s, at most 4 s) plus DDS start and
# shutdown, on a loaded machine.
REFUSE_TIMEOUT = 30.0
UP_TIMEOUT = 30.0


def run_second(binary, ros_args=()):
    """Run the node binary to its end (it is expected to refuse): the
    CompletedProcess, stderr apart from stdout."""
    env = dict(os.environ)
    env.setdefault("RUST_LOG", "info")
    return subprocess.run(node_argv(binary, ros_args), env=env, stdin=subprocess.DEVNULL,
                          capture_output=True, text=True, timeout=REFUSE_TIMEOUT)


def assert_refused(result, fqn):
    out = f"--- stdout ---\n{result.stdout[-3000:]}\n--- stderr ---\n{result.stderr[-3000:]}"
    assert result.returncode == 1, f"exit status {result.returncode}, expected 1\n{out}"
    assert REFUSAL.format(fqn=fqn) in result.stderr, out


class Watcher(Peer):
    """An rclpy peer recording a node's twists and counting its endpoints."""

    __test__ = False

    def __init__(self, domain, priv):
        super().__init__("duplicate_watcher", domain)
        self.priv = priv
        self.twists = self.record(TwistStamped, f"{priv}/cmd_twist", reliable_qos(100))

    def twist_publishers(self):
        return self.node.count_publishers(f"{self.priv}/cmd_twist")

    def action_servers(self):
        return self.node.count_services(f"{self.priv}/manipulate/_action/send_goal")

    def wait_up(self, node, ns="/"):
        """The node is in the graph and its twists reach us."""
        try:
            self.wait_node(NAME, ns, timeout=UP_TIMEOUT)
            wait_for(lambda: self.twists, UP_TIMEOUT, f"a first twist on {self.priv}/cmd_twist")
        except AssertionError:
            raise AssertionError(f"node {self.priv} not up; its output:\n{node.output()[-3000:]}")


@pytest.fixture
def started():
    """Children started by a test, stopped at its end (output printed for a failure)."""
    children = []
    yield children
    for child in children:
        child.stop()
        print(f"--- {' '.join(child.argv)} (rc={child.returncode}) ---\n{child.output()[-3000:]}")


def test_second_node_with_the_same_name_refuses(node_binary, ros_domain, started):
    with Watcher(ros_domain, f"/{NAME}") as w:
        first = start_node(node_binary)
        started.append(first)
        w.wait_up(first)
        wait_for(lambda: w.action_servers() == 1, UP_TIMEOUT, "the first node's action server in the graph")
        # While the second one runs, the graph never shows a second twist
        # publisher or action server.
        seen = {"twist": 0, "action": 0}
        done = threading.Event()

        def sample():
            while not done.is_set():
                seen["twist"] = max(seen["twist"], w.twist_publishers())
                seen["action"] = max(seen["action"], w.action_servers())
                time.sleep(0.05)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        try:
            result = run_second(node_binary)
        finally:
            done.set()
            sampler.join(timeout=5)
        assert_refused(result, f"/{NAME}")
        assert seen == {"twist": 1, "action": 1}, seen
        # The first one runs on and answers.
        assert first.poll() is None, first.output()[-3000:]
        assert w.twist_publishers() == 1
        n = w.count(w.twists)
        wait_for(lambda: w.count(w.twists) > n, 10, "twists from the first node after the refusal")
        response = w.call(Trigger, f"/{NAME}/stop", Trigger.Request(), timeout=15)
        assert response.success, response.message
        assert first.poll() is None


@pytest.mark.parametrize("parameter_services", [True, False], ids=["with_parameter_services", "bare"])
def test_an_rclpy_node_with_the_name_makes_it_refuse(node_binary, ros_domain, parameter_services):
    # With parameter services (rclpy's default) the endpoints give the node
    # away; without, its participant's node list on ros_discovery_info does.
    with Peer("duplicate_watcher", ros_domain) as peer:
        other = rclpy.create_node(NAME, context=peer.context, start_parameter_services=parameter_services)
        peer.nodes.append(other)
        peer.executor.add_node(other)
        peer.wait_node(NAME, "/", timeout=UP_TIMEOUT)
        result = run_second(node_binary)
        assert_refused(result, f"/{NAME}")
        assert peer.node.count_publishers(f"/{NAME}/cmd_twist") == 0


def test_the_same_name_in_another_namespace_starts(node_binary, ros_domain, started):
    with Watcher(ros_domain, f"/{NAME}") as root, Watcher(ros_domain, f"/other/{NAME}") as other:
        first = start_node(node_binary)
        started.append(first)
        root.wait_up(first)
        second = start_node(node_binary, ["-r", "__ns:=/other"])
        started.append(second)
        other.wait_up(second, "/other")
        assert first.poll() is None and second.poll() is None
        assert "already running" not in second.output(), second.output()[-3000:]
        # Each serves its own namespace.
        assert root.twist_publishers() == 1 and other.twist_publishers() == 1
        response = other.call(Trigger, f"/other/{NAME}/stop", Trigger.Request(), timeout=15)
        assert response.success, response.message


def test_two_started_together_do_not_both_run(node_binary, ros_domain, started):
    # A launch file that starts the node twice: started within milliseconds,
    # neither has a node in the graph yet; the one that sees the other's
    # claim on the name refuses (graph.rs), maybe both; never both run.
    with Watcher(ros_domain, f"/{NAME}") as w:
        pair = [start_node(node_binary), start_node(node_binary)]
        started.extend(pair)
        wait_for(lambda: any(c.poll() is not None for c in pair), REFUSE_TIMEOUT, "one of the two to refuse")
        # A second refusal comes at about the same moment: 10 s is ample.
        for child in pair:
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                continue  # the one that runs
            assert child.returncode == 1, child.output()[-3000:]
            assert REFUSAL.format(fqn=f"/{NAME}") in child.output(), child.output()[-3000:]
        running = [c for c in pair if c.poll() is None]
        assert len(running) <= 1
        if running:
            # The one that runs works; the endpoints of one that refused
            # after making them leave the graph.
            w.wait_up(running[0])
            wait_for(lambda: w.twist_publishers() == 1, UP_TIMEOUT, "a single twist publisher")
