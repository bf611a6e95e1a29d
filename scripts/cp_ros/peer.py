"""An rclpy participant of its own, for the Python peers of the node (tests,
mock PR2, experiment runner, benchmark, self-test): a private rclpy context
(so nothing touches the default one), a node, an executor spun by a thread of
its own; QoS profiles; waits with deadlines for matching, nodes and messages
(never a fixed sleep); recording of messages; service calls; the one helper
for Manipulate goals (send, acceptance, result).

    with Peer("test_peer", domain_id) as peer:
        twists = peer.record(TwistStamped, "/test/compliant_pivot/cmd_twist", reliable_qos(200))
        pub = peer.node.create_publisher(WrenchStamped, "/test/compliant_pivot/wrench", sensor_qos())
        peer.wait_matched(pub)                      # the node subscribes to it
        wait_for(lambda: twists, 10.0, "a twist")   # or peer.wait(...) without a spin thread
        action = peer.action_client(Manipulate, "/test/compliant_pivot/manipulate")
        run = send_goal(action, manipulate_goal(mode=0, approach=True, x_d=0.0, theta_d=0.3,
                                                f_d=-1.25, duration=10.0))
        assert run.accepted
        response = run.result(timeout=20.0)        # .status, .result

Set the environment first (cp_ros.env): rcl reads ROS_AUTOMATIC_DISCOVERY_RANGE
when the context is initialised.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, List, Optional, Sequence, Tuple

import rclpy
from rclpy.action import ActionClient
from rclpy.client import Client
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

from .wait import WaitTimeout, wait_for

__all__ = ["GoalRun", "Peer", "WaitTimeout", "latched_qos", "manipulate_goal", "matched", "reliable_qos",
           "send_goal", "sensor_qos", "wait_for", "wait_future"]


# ---------------------------------------------------------------------------
# QoS

def sensor_qos(depth: int = 10) -> QoSProfile:
    """Best effort, keep last ``depth``: the node's sensor inputs (wrench, poses)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)


def reliable_qos(depth: int = 10) -> QoSProfile:
    """Reliable, keep last ``depth``: the node's outputs, the twist command."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def latched_qos(depth: int = 1) -> QoSProfile:
    """Reliable, transient local: /tf_static."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


# ---------------------------------------------------------------------------
# Waits (WaitTimeout and wait_for are cp_ros.wait's, here for convenience)

def wait_future(future, timeout: float, what: str):
    """The result of an rclpy future completed by a spinning executor."""
    wait_for(future.done, timeout, what, step=0.005)
    return future.result()


def matched(endpoint) -> bool:
    """A publisher has a subscription, a subscription a publisher, a service
    or action client its server."""
    if isinstance(endpoint, Publisher):
        return endpoint.get_subscription_count() > 0
    if isinstance(endpoint, Subscription):
        return endpoint.get_publisher_count() > 0
    if isinstance(endpoint, ActionClient):
        return endpoint.server_is_ready()
    if isinstance(endpoint, Client):
        return endpoint.service_is_ready()
    raise TypeError(f"cannot tell whether a {type(endpoint).__name__} is matched")


def _endpoint_name(endpoint) -> str:
    for attr in ("topic_name", "srv_name", "_action_name"):
        name = getattr(endpoint, attr, None)
        if name:
            return str(name)
    return type(endpoint).__name__


# ---------------------------------------------------------------------------
# The participant

Recorded = List[Tuple[float, Any]]   # (time.monotonic() at arrival, message)


class Peer:
    """An rclpy context and node of its own, on ``domain_id`` (default: the
    environment's ROS_DOMAIN_ID), with ``args`` (ROS arguments: remaps, ...).
    ``spin``: an executor thread serves the callbacks (``threads`` > 1: a
    multi-threaded executor); else call ``spin_once``.  rclpy installs no
    signal handlers: SIGINT stays the program's."""

    def __init__(self, name: str, domain_id: Optional[int] = None, *, args: Optional[Sequence[str]] = None,
                 spin: bool = True, threads: int = 1, spin_timeout: float = 0.02):
        self.context = rclpy.Context()
        init_kw = {} if domain_id is None else {"domain_id": domain_id}
        rclpy.init(args=None if args is None else list(args), context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO, **init_kw)
        self.node = rclpy.create_node(name, context=self.context)
        self.nodes = [self.node]
        self._clients = {}
        self.lock = threading.Lock()
        self.executor = (MultiThreadedExecutor(num_threads=threads, context=self.context) if threads > 1
                         else SingleThreadedExecutor(context=self.context))
        self.executor.add_node(self.node)
        self._spin_timeout = spin_timeout
        # Held around each spin_once and while an action client is built:
        # rclpy's ActionClient registers itself with the node before it has
        # its lock, and an executor iterating the waitables meanwhile dies of
        # an AttributeError (seen once in the suite: the peer's thread gone,
        # no message after it).
        self._spin_lock = threading.RLock()
        self._building = threading.Event()   # the spin loop stands aside (no lock starvation)
        self._done = threading.Event()
        self._thread = None
        if spin:
            self._thread = threading.Thread(target=self._spin, name=f"{name}_spin", daemon=True)
            self._thread.start()

    def _spin(self):
        while not self._done.is_set() and self.context.ok():
            if self._building.is_set():
                time.sleep(0.001)
                continue
            try:
                with self._spin_lock:
                    self.executor.spin_once(timeout_sec=self._spin_timeout)
            except Exception as exc:
                if self._done.is_set() or not self.context.ok():
                    return
                # An entity destroyed while the executor waited on it (a client
                # or subscription removed from another thread): rclpy raises
                # InvalidHandle once; the thread must spin on, or every later
                # callback of this peer is lost.
                if type(exc).__name__ == "InvalidHandle":
                    continue
                raise

    @property
    def spinning(self) -> bool:
        return self._thread is not None

    def spin_once(self, timeout: float = 0.02) -> None:
        """Serve callbacks for up to ``timeout`` s (a Peer made with spin=False)."""
        self.executor.spin_once(timeout_sec=timeout)

    def add_node(self, name: str):
        """Another node on this context, served by the same executor."""
        node = rclpy.create_node(name, context=self.context)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def remove_node(self, node) -> None:
        self.executor.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    # -- waits ---------------------------------------------------------------------------

    def wait(self, predicate: Callable[[], Any], timeout: float, what: str, step: float = 0.01):
        """``wait_for``, spinning meanwhile when no thread does."""
        if self.spinning:
            return wait_for(predicate, timeout, what, step)
        deadline = time.monotonic() + timeout
        while True:
            r = predicate()
            if r:
                return r
            if time.monotonic() >= deadline:
                raise WaitTimeout(f"timed out after {timeout} s waiting for {what}")
            self.spin_once(step)

    def wait_matched(self, *endpoints, timeout: float = 15.0, what: Optional[str] = None) -> None:
        """Wait until every endpoint has a peer: a publisher a subscription, a
        subscription a publisher, a service or action client its server."""
        pending = lambda: [e for e in endpoints if not matched(e)]  # noqa: E731
        try:
            self.wait(lambda: not pending(), timeout, what or "matching endpoints")
        except WaitTimeout as e:
            names = ", ".join(_endpoint_name(x) for x in pending())
            raise WaitTimeout(f"{e} (unmatched: {names})") from None

    def wait_node(self, name: str, namespace: str = "/", timeout: float = 15.0) -> None:
        """Wait until node ``namespace``/``name`` is in the graph."""
        self.wait(lambda: (name, namespace) in self.node.get_node_names_and_namespaces(), timeout,
                  f"node {namespace.rstrip('/')}/{name} in the graph")

    # -- messages ------------------------------------------------------------------------

    def record(self, msg_type, topic: str, qos: QoSProfile, store: Optional[Recorded] = None,
               on_message: Optional[Callable[[Any], None]] = None) -> Recorded:
        """Subscribe and append (arrival time.monotonic(), message) to
        ``store`` (a new list by default), under ``self.lock``, then call
        ``on_message(message)`` (still under the lock); returns the store."""
        store = [] if store is None else store

        def callback(msg):
            t = time.monotonic()
            with self.lock:
                store.append((t, msg))
                if on_message is not None:
                    on_message(msg)
        self.node.create_subscription(msg_type, topic, callback, qos)
        return store

    def since(self, store: Recorded, t: float) -> Recorded:
        """The recorded (time, message) pairs that arrived at or after ``t``."""
        with self.lock:
            return [(ts, m) for ts, m in store if ts >= t]

    def last(self, store: Recorded):
        """The last message recorded, or None."""
        with self.lock:
            return store[-1][1] if store else None

    def count(self, store: Recorded, since: float = float("-inf")) -> int:
        with self.lock:
            return sum(1 for ts, _ in store if ts >= since)

    # -- services and actions ------------------------------------------------------------

    def service_client(self, srv_type, name: str) -> Client:
        """The client of service ``name`` (made once, then reused)."""
        key = (srv_type, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """Call service ``name``: the response; WaitTimeout when the service
        is not there or does not answer within ``timeout`` s."""
        client = self.service_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise WaitTimeout(f"service {name} not available within {timeout} s")
        return wait_future(client.call_async(request), timeout, f"a response from {name}")

    def action_client(self, action_type, name: str, **kw) -> ActionClient:
        self._building.set()
        try:
            with self._spin_lock:
                return ActionClient(self.node, action_type, name, **kw)
        finally:
            self._building.clear()

    # -- end -------------------------------------------------------------------------------

    def close(self) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            for node in self.nodes:
                node.destroy_node()
            self.nodes.clear()
        finally:
            self.context.try_shutdown()

    def __enter__(self) -> "Peer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---------------------------------------------------------------------------
# Manipulate goals

def manipulate_goal(**fields):
    """A compliant_pivot_msgs/action/Manipulate goal with the given fields
    (mode, approach, x_d, theta_d, f_d, duration; an unknown name is an error)."""
    from compliant_pivot_msgs.action import Manipulate

    goal = Manipulate.Goal()
    for name, value in fields.items():
        if name not in goal.get_fields_and_field_types():
            raise AttributeError(f"Manipulate.Goal has no field {name!r}")
        setattr(goal, name, value)
    return goal


class GoalRun:
    """A goal that was answered: ``accepted``, the feedback received
    ((time.monotonic(), FeedbackMessage) pairs, still growing), the wall-clock
    times it was sent and answered (comparable with message stamps), and
    ``result`` / ``cancel``."""

    def __init__(self, handle, feedback: Recorded, sent_wall: float, answered_wall: float):
        self.handle = handle
        self.feedback = feedback
        self.sent_wall = sent_wall
        self.answered_wall = answered_wall
        self._result_future = None

    @property
    def accepted(self) -> bool:
        return bool(self.handle.accepted)

    def result(self, timeout: float = 10.0):
        """The GetResult response (``status``, ``result``) of an accepted
        goal; WaitTimeout when it does not come within ``timeout`` s."""
        if not self.accepted:
            raise RuntimeError("the goal was not accepted: it has no result")
        if self._result_future is None:
            self._result_future = self.handle.get_result_async()
        return wait_future(self._result_future, timeout, "the goal result")

    def cancel(self, timeout: float = 5.0):
        """Ask to cancel; the CancelGoal response."""
        return wait_future(self.handle.cancel_goal_async(), timeout, "the cancel response")


def send_goal(client: ActionClient, goal, timeout: float = 10.0, record_feedback: bool = True) -> GoalRun:
    """Send ``goal`` (a Manipulate.Goal: ``manipulate_goal``) through
    ``client`` of a spinning Peer: wait for the server and for the answer,
    ``timeout`` s each (WaitTimeout past them).  The returned GoalRun tells
    whether it was accepted, collects the feedback (unless not
    ``record_feedback``) and waits for the result."""
    if not client.wait_for_server(timeout_sec=timeout):
        raise WaitTimeout(f"action server {_endpoint_name(client)} not found within {timeout} s")
    feedback: Recorded = []
    sent = time.time()
    on_feedback = (lambda m: feedback.append((time.monotonic(), m))) if record_feedback else None
    future = client.send_goal_async(goal, feedback_callback=on_feedback)
    handle = wait_future(future, timeout, "the goal response")
    return GoalRun(handle, feedback, sent, time.time())
