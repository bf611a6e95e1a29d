"""A clean exit: on SIGINT or SIGTERM the node leaves the ROS graph at once.

Run with the venv of scripts/setup_venv.sh:

    .venv/bin/python -m pytest -s tests/python/test_exit.py

An rclpy peer on the test's own ROS_DOMAIN_ID watches the graph while the
node starts; once the peer lists the node's topics, services and action, the
node gets the signal.  The test asserts that the process exits with status 0
and no '[ERROR] ' line (rcutils' console format), and that the peer's graph lists none of the node's
endpoints (topic and service names it added, and no publisher or
subscription of the node left on the topics the peer shares with it:
/rosout, /parameter_events) -- both within loose bounds, as the machine may
be loaded.  The measured exit and graph-clear times are printed (pytest -s)
and kept in the test's report properties: the targets (exit within 0.5 s,
graph clear within 1 s) are checked by measurement, not by assertion.
Without a disposal the endpoints would stay listed until the participant
lease ends (about 50 s), as after SIGKILL.
"""

import signal
import time

import pytest

from cp_ros.peer import Peer, wait_for
from cp_ros.process import start_node

NS, NAME = "/exit", "compliant_pivot"
EXIT_BOUND = 3.0  # s, loose (target 0.5 s, measured and reported)
CLEAR_BOUND = 5.0  # s, loose (target 1 s, measured and reported)
SHARED = ("/rosout", "/parameter_events")  # topics the watcher has too


class GraphWatcher(Peer):
    """An rclpy peer reading the ROS graph (no endpoints of its own beyond rclpy's)."""

    __test__ = False

    def __init__(self, domain):
        super().__init__("exit_watcher", domain)
        time.sleep(0.2)  # its own endpoints discovered locally
        self.base_topics = self.topics()
        self.base_services = self.services()
        self.base_counts = self.counts()

    def topics(self):
        return {name for name, _ in self.node.get_topic_names_and_types()}

    def services(self):
        return {name for name, _ in self.node.get_service_names_and_types()}

    def counts(self):
        """Publishers and subscriptions on the topics listed before the node started."""
        n = self.node
        return {t: (n.count_publishers(t), n.count_subscribers(t)) for t in getattr(self, "base_topics", SHARED)}

    def node_listed(self):
        return (NAME, NS) in self.node.get_node_names_and_namespaces()

    def added(self):
        """What the graph lists beyond the watcher's own: (topics, services, shared-topic counts)."""
        counts = {t: c for t, c in self.counts().items() if c != self.base_counts.get(t)}
        return self.topics() - self.base_topics, self.services() - self.base_services, counts


@pytest.fixture
def watcher(ros_environment, ros_domain):
    w = GraphWatcher(ros_domain)
    yield w
    w.close()


def node_endpoints_listed(w, timeout=20.0):
    """Wait until the watcher lists the node with its topics, services and action."""
    priv = f"{NS}/{NAME}"

    def complete():
        topics, services, counts = w.added()
        have_action = any(s.startswith(f"{priv}/manipulate/_action/") for s in services)
        return (w.node_listed() and have_action and all(t in counts for t in SHARED)
                and sum(t.startswith(priv) for t in topics | set(counts)) >= 3
                and sum(s.startswith(priv) for s in services) >= 6)

    wait_for(complete, timeout, "the node's topics, services and action in the watcher's graph")
    time.sleep(0.5)  # the rest of the node's endpoints, discovered a little later
    return w.added()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_leaves_the_graph(node_binary, watcher, sig, record_property):
    node = start_node(node_binary, ("-r", f"__ns:={NS}"))
    try:
        topics, services, counts = node_endpoints_listed(watcher)
        time.sleep(0.5)  # running a little while
        t0 = time.monotonic()
        node.proc.send_signal(sig)
        rc = node.wait(timeout=EXIT_BOUND + 5.0)
        exit_s = time.monotonic() - t0

        def cleared():
            t, s, c = watcher.added()
            return not t and not s and not c and not watcher.node_listed()

        clear_s = None
        try:
            wait_for(cleared, t0 + CLEAR_BOUND + 1.0 - time.monotonic(), "the node's endpoints gone from the graph")
            clear_s = time.monotonic() - t0
        except Exception:
            pass
        left = watcher.added()
    finally:
        node.stop()
    out = node.output()
    print(f"\n{sig.name}: exit {exit_s:.3f} s, graph clear "
          f"{'never' if clear_s is None else f'{clear_s:.3f} s'} "
          f"(had {len(topics)} topics, {len(services)} services, shared {sorted(counts)})")
    record_property("exit_s", round(exit_s, 3))
    record_property("graph_clear_s", None if clear_s is None else round(clear_s, 3))
    assert rc == 0, f"exit status {rc}\n{out}"
    assert exit_s < EXIT_BOUND, f"{sig.name}: exit took {exit_s:.2f} s\n{out}"
    errors = [line for line in out.splitlines() if "[ERROR] " in line]
    assert not errors, "ERROR lines at exit:\n" + "\n".join(errors)
    assert "left the ROS graph" in out, out
    assert clear_s is not None and clear_s < CLEAR_BOUND, (
        f"{sig.name}: still listed {CLEAR_BOUND} s after the signal: topics {sorted(left[0])}, "
        f"services {sorted(left[1])}, shared-topic counts {left[2]} (before: {watcher.base_counts})")
