"""The experiments' rclpy side (a cp_ros Peer): records the node's
``~/state`` and the mock's ground truth, calls ``~/tare`` and ``~/stop``,
sends Manipulate goals, gates the lock-step mock, probes the twist.  The
protocol of a run (experiments/protocol.py) drives it."""

from __future__ import annotations

import time
from typing import Dict, List, NamedTuple, Optional, Tuple, Union

from cp_ros.messages import stamp_s, twist_values

from .analysis import GtRow, StateRow

NODE_NAME = "compliant_pivot"
PRIV = f"/{NODE_NAME}"
# The lock-step mock's gate (it runs until the stamp published here) and its
# report of where it waits.
GATE_TOPIC = "/pr2/sim/run_until"
PAUSED_TOPIC = "/pr2/sim/paused"


def state_row(m) -> StateRow:
    """The record of a ContactState: the covariance's diagonal (4 x 4, row
    major: x_c, theta_c, f_c, k_s) and the command (x, y, theta) by name."""
    var_x_c, var_theta_c, var_f_c, var_k_s = (m.covariance[i * 4 + i] for i in range(4))
    cmd_x, cmd_y, cmd_theta = m.command
    return StateRow(stamp=stamp_s(m), mode=m.mode, x_c=m.x_c, theta_c=m.theta_c, f_c=m.f_c, k_s=m.k_s,
                    var_x_c=var_x_c, var_theta_c=var_theta_c, var_f_c=var_f_c, var_k_s=var_k_s,
                    x_e=m.x_e, y_e=m.y_e, theta_e=m.theta_e, f_e=m.f_e, tau_e=m.tau_e, nis=m.nis,
                    x_d=m.x_d, theta_d=m.theta_d, f_d=m.f_d, cmd_x=cmd_x, cmd_y=cmd_y, cmd_theta=cmd_theta,
                    in_contact=float(m.in_contact), saturated=float(m.saturated),
                    force_guard=float(m.force_guard), initialised=float(m.initialised), fault=m.fault)


def gt_row(m) -> GtRow:
    return GtRow(stamp=stamp_s(m), in_contact=float(m.in_contact), x_c=m.x_c, theta_c=m.theta_c, f_c=m.f_c,
                 k_s=m.k_s, x_e=m.x_e, y_e=m.y_e, theta_e=m.theta_e, deflection=m.deflection)


class Received(NamedTuple):
    """The last sample of a topic and this machine's clock when it came."""
    wall_time: float
    row: Union[StateRow, GtRow]


class TwistSample(NamedTuple):
    """One /pr2/l_arm_twist seen by the probe after a goal."""
    stamp: float
    max_abs: float       # max |component|
    frame: str


def _last_state(s: Optional[Received]) -> str:
    return "none" if s is None else f"stamp {s.row.stamp:.3f}, x_e {s.row.x_e:.4f}, fault {s.row.fault!r}"


def _last_gt(g: Optional[Received]) -> str:
    return "none" if g is None else f"stamp {g.row.stamp:.3f}"


class Client:
    """The experiment's rclpy side (a cp_ros Peer): records ~/state and the
    ground truth, calls ~/tare and ~/stop, sends Manipulate goals, probes
    the twist."""

    def __init__(self, domain: int, node_ns: str = PRIV):
        from compliant_pivot_msgs.msg import ContactState, GroundTruth
        from cp_ros.peer import Peer, reliable_qos
        from std_srvs.srv import Trigger
        from compliant_pivot_msgs.action import Manipulate

        self.Trigger = Trigger
        self.peer = Peer("experiment_runner", domain, spin_timeout=0.05)
        self.lock = self.peer.lock
        self.recording = False
        self.states: List[StateRow] = []
        self.gts: List[GtRow] = []
        self.last_state: Optional[Received] = None
        self.last_gt: Optional[Received] = None
        # Lock-step flow control (FLOW_WINDOW): the gate follows the recording.
        self.follow_ns: Optional[int] = None
        self.gate_ns = 0
        self.node_ns = node_ns
        n = self.peer.node
        n.create_subscription(ContactState, f"{node_ns}/state", self._on_state, reliable_qos(100))
        n.create_subscription(GroundTruth, "/pr2/ground_truth", self._on_gt, reliable_qos(100))
        self.action = self.peer.action_client(Manipulate, f"{node_ns}/manipulate")
        # Lock-step: the gate of the mock (run until) and its pauses.
        from rosgraph_msgs.msg import Clock
        from cp_ros.peer import latched_qos
        self.Clock = Clock
        self.paused_ns: Optional[int] = None
        self.gate_pub = n.create_publisher(Clock, GATE_TOPIC, latched_qos(1))
        n.create_subscription(Clock, PAUSED_TOPIC, self._on_paused, latched_qos(1))

    def _on_paused(self, msg):
        with self.lock:
            self.paused_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def run_until(self, ns: int) -> None:
        """Lock-step: let the mock step up to sim time ``ns`` (then hold)."""
        from builtin_interfaces.msg import Time
        with self.lock:
            self.paused_ns = None
        self.gate_pub.publish(self.Clock(clock=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))

    def wait_paused(self, ns: int, timeout: float) -> bool:
        """Lock-step: the mock holds after the step at sim time ``ns``."""
        from cp_ros.peer import WaitTimeout, wait_for
        try:
            wait_for(lambda: self.paused_ns == ns, timeout, f"the mock paused at {ns / 1e9:.3f}", step=0.01)
            return True
        except WaitTimeout:
            return False

    def wait_inputs_sim(self, until: float, x_e0: float, timeout: float) -> Optional[str]:
        """Lock-step: the node's state stamped at ``until`` (sim time, the
        mock's pause) without fault and x_e at the start pose, and ground
        truth up to it.  None when ready, else what was missing."""
        from cp_ros.peer import WaitTimeout, wait_for

        def ready():
            with self.lock:
                s, g = self.last_state, self.last_gt
            return (s is not None and s.row.stamp >= until - 0.0105 and not s.row.fault
                    and abs(s.row.x_e - x_e0) <= 0.005 and g is not None and g.row.stamp >= until - 0.0105)
        try:
            wait_for(ready, timeout, "the node's inputs", step=0.01)
            return None
        except WaitTimeout:
            pass
        with self.lock:
            s, g = self.last_state, self.last_gt
        return (f"node inputs not ready at sim time {until:.3f} (last state: {_last_state(s)}; "
                f"ground truth: {_last_gt(g)})")

    def wait_stamps(self, stamp: float, timeout: float) -> bool:
        """Lock-step: a state and a ground truth stamped at or after ``stamp`` arrived."""
        from cp_ros.peer import WaitTimeout, wait_for

        def ready():
            with self.lock:
                s, g = self.last_state, self.last_gt
            return s is not None and g is not None and s.row.stamp >= stamp and g.row.stamp >= stamp
        try:
            wait_for(ready, timeout, "states up to the result", step=0.01)
            return True
        except WaitTimeout:
            return False

    def _on_state(self, msg):
        row = state_row(msg)
        with self.lock:
            self.last_state = Received(time.time(), row)
            if self.recording:
                self.states.append(row)
        self._follow()

    def _on_gt(self, msg):
        row = gt_row(msg)
        with self.lock:
            self.last_gt = Received(time.time(), row)
            if self.recording:
                self.gts.append(row)
        self._follow()

    def follow(self, window: float, from_s: float) -> None:
        """Lock-step flow control: from now on the mock may step up to
        ``window`` s of sim time past the older of the last ~/state and
        ground truth received (from ``from_s`` until they come)."""
        with self.lock:
            self.follow_ns = int(round(window * 1e9))
            self.gate_ns = 0
        self._follow(int(round(from_s * 1e9)))

    def unfollow(self, ns: int) -> None:
        """End flow control; the mock runs up to ``ns``."""
        with self.lock:
            self.follow_ns = None
        self.run_until(ns)

    def _follow(self, floor_ns: int = 0) -> None:
        with self.lock:
            if self.follow_ns is None:
                return
            seen = [r.row.stamp for r in (self.last_state, self.last_gt) if r is not None]
            base = max(floor_ns, int(round(min(seen) * 1e9)) if len(seen) == 2 else 0)
            until = base + self.follow_ns
            if until < self.gate_ns + 10_000_000:
                return
            self.gate_ns = until
        self.run_until(until)

    # -- recording ---------------------------------------------------------------------
    def start_recording(self):
        with self.lock:
            self.states, self.gts = [], []
            self.recording = True

    def stop_recording(self) -> Tuple[List[StateRow], List[GtRow]]:
        with self.lock:
            self.recording = False
            return self.states, self.gts

    # -- waits ---------------------------------------------------------------------------
    def wait_node(self, timeout: float) -> bool:
        """The node's action server and tare service are up."""
        from cp_ros.peer import WaitTimeout

        tare = self.peer.service_client(self.Trigger, f"{self.node_ns}/tare")
        try:
            self.peer.wait_matched(self.action, tare, timeout=timeout, what="the node's action server and ~/tare")
        except WaitTimeout:
            return False
        return True

    def wait_inputs(self, since_wall: float, x_e0: float, timeout: float) -> Optional[str]:
        """Wait until the node's state shows the mock's inputs: a state
        stamped after ``since_wall`` (the mock's stamps are this machine's
        clock), no fault, x_e at the start pose, and ground truth arriving.
        Returns None when ready, else what was missing."""
        from cp_ros.peer import WaitTimeout, wait_for

        def ready():
            with self.lock:
                s, g = self.last_state, self.last_gt
            now = time.time()
            if s is None or s.row.stamp < since_wall or now - s.wall_time > 0.5:
                return False
            if s.row.fault or abs(s.row.x_e - x_e0) > 0.005:
                return False
            return g is not None and g.row.stamp >= since_wall and now - g.wall_time < 0.5
        try:
            wait_for(ready, timeout, "the node's inputs", step=0.02)
            return None
        except WaitTimeout:
            pass
        with self.lock:
            s, g = self.last_state, self.last_gt
        return (f"node inputs not ready after {timeout:.0f} s (last state: {_last_state(s)}; "
                f"ground truth: {_last_gt(g)}; since {since_wall:.3f})")

    def _trigger(self, name: str, timeout: float):
        """Call ``~/<name>`` (std_srvs/Trigger): the response, or None."""
        from cp_ros.peer import WaitTimeout

        try:
            return self.peer.call(self.Trigger, f"{self.node_ns}/{name}", self.Trigger.Request(), timeout)
        except WaitTimeout:
            return None

    def tare(self, timeout: float = 30.0):
        # The reply comes once the tare has measured (sensor.tare_time of stamps).
        return self._trigger("tare", timeout)

    def tare_async(self, timeout: float = 30.0):
        """Ask for ``~/tare`` and return its future (lock-step: the mock must
        run through the tare before it can answer); None if no service."""
        client = self.peer.service_client(self.Trigger, f"{self.node_ns}/tare")
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        return client.call_async(self.Trigger.Request())

    def stop_node_goal(self, timeout: float = 3.0):
        return self._trigger("stop", timeout)

    def current_mode(self) -> Optional[int]:
        with self.lock:
            return None if self.last_state is None else int(self.last_state.row.mode)

    # -- goal --------------------------------------------------------------------------
    def run_goal(self, mode: int, targets: Dict[str, float], duration: float, timeout: float,
                 on_answer=None, request_timeout: float = 10.0) -> Dict:
        """Send the goal (approach first) and wait for the result;
        ``on_answer()`` is called once the goal is answered (lock-step: the
        mock is let go then); ``request_timeout``: wall-clock bound on the
        answer."""
        from cp_ros.peer import WaitTimeout, manipulate_goal, send_goal

        goal = manipulate_goal(mode=mode, approach=True, x_d=targets["x_d"], theta_d=targets["theta_d"],
                               f_d=targets["f_d"], duration=float(duration))
        out: Dict = {"t_send": time.time()}
        try:
            run = send_goal(self.action, goal, timeout=request_timeout, record_feedback=False)
        except WaitTimeout:
            out["error"] = f"no answer to the goal request in {request_timeout:g} s"
            return out
        out["t_send"] = run.sent_wall
        out["t_answer"] = run.answered_wall
        out["accepted"] = run.accepted
        if on_answer is not None:
            on_answer()
        if not run.accepted:
            return out
        try:
            res = run.result(timeout)
        except WaitTimeout:
            out["error"] = f"no result in {timeout:.0f} s: goal cancelled"
            try:
                run.cancel(3.0)
            except WaitTimeout:
                pass
            self.stop_node_goal()
            return out
        out["t_result"] = time.time()
        out["status"] = int(res.status)
        out["success"] = bool(res.result.success)
        out["message"] = str(res.result.message)
        fs = res.result.final_state
        out["final_stamp"] = stamp_s(fs)
        out["final_state"] = {k: float(getattr(fs, k)) for k in ("x_c", "theta_c", "f_c", "k_s")}
        out["final_state"]["mode"] = int(fs.mode)
        out["final_state"]["fault"] = str(fs.fault)
        return out

    # -- twist probe -------------------------------------------------------------------
    def probe_twist(self, window: float = 0.5, timeout: float = 3.0) -> Dict:
        """Listen to /pr2/l_arm_twist (best effort: the node writes reliably,
        a best-effort reader matches) for ``window`` seconds after the first
        message (at most ``timeout``), through a subscription made for it,
        so the runner does not take 1 kHz messages during the goal."""
        from cp_ros.peer import sensor_qos
        from geometry_msgs.msg import TwistStamped

        rec: List[TwistSample] = []
        first: List[float] = []                    # monotonic time of the first message

        def cb(m):
            mx = max(abs(c) for c in twist_values(m))
            with self.lock:
                rec.append(TwistSample(stamp=stamp_s(m), max_abs=mx, frame=m.header.frame_id))
                if not first:
                    first.append(time.monotonic())
        node = self.peer.node
        sub = node.create_subscription(TwistStamped, "/pr2/l_arm_twist", cb, sensor_qos(10))
        t0 = time.monotonic()
        try:
            while True:
                now = time.monotonic()
                with self.lock:
                    t_first = first[0] if first else None
                if t_first is not None and now - t_first >= window:
                    break
                if t_first is None and now - t0 >= timeout:
                    break
                time.sleep(0.02)
        finally:
            node.destroy_subscription(sub)
        with self.lock:
            rec = list(rec)
        return {"n": len(rec), "max_abs": max((r.max_abs for r in rec), default=None),
                "zero": bool(rec) and all(r.max_abs == 0.0 for r in rec)}

    def close(self):
        self.peer.close()
