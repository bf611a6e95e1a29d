"""Fault injection against the node binary's safety envelope, real DDS.

    COMPLIANT_PIVOT_BIN=$PWD/target/debug/compliant_pivot \\
        .venv/bin/python -m pytest -q tests/python/test_faults.py

The test process is the robot: a static plant in contact (mock_pr2.physics,
noise-free: the grasp 8 cm above a level table, theta_e 1.2 rad, the bar's
tip on the table, |f_c| ~ 1.4 N) published on ~/wrench, ~/ee_pose and
~/surface_pose at ~500 Hz from a feeder thread, stamps from the wall clock.
The pose does not follow the twist.  Every twist on ~/cmd_twist is recorded.

Each row of FAULTS: a fresh node on its own ROS_DOMAIN_ID, a regulation goal
(approach=false) accepted and moving, then the fault injected by the feeder
(a change of the published messages, for some samples, some time or until
cleared).  Then: (a) no twist of the whole run above the safety.max_* speeds
or non-finite; (b) a zero twist within the row's bound after the first faulty
message (generous: the machine is loaded); (c) the goal aborted with the
fault's text; (d) once the fault is gone a new goal in the same node is
accepted, moves and succeeds, its estimate within 2 mm / 0.01 rad of the
plant's truth.
The refused goals share one node: refused, the reason in the node's log, no
motion.
"""

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Optional

import pytest

from action_msgs.msg import GoalStatus
from compliant_pivot_msgs.action import Manipulate
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped

from cp_ros.peer import Peer, manipulate_goal, reliable_qos, send_goal, sensor_qos, wait_for
from cp_ros.process import start_node
from mock_pr2.physics import MockPR2Physics, PhysicsParams

# The feeder is Python on a loaded 2-core machine: timeouts above its jitter
# (as test_node.py); the safety.* parameters are the defaults.
TIMEOUTS = {"wrench": 0.15, "ee_pose": 0.25, "surface_pose": 0.6}
# With the wrench timeout above estimator.max_dt (0.1 s), a feeder stall
# between the two (seen with both cores busy) re-initialised the estimate
# mid-goal without a fault, and the recovery goal ended "contact lost": the
# estimator tolerates what the timeout tolerates.
LOOSE = [f"timeouts.{k}:={v}" for k, v in TIMEOUTS.items()] + [f"estimator.max_dt:={TIMEOUTS['wrench']}"]
MAX_V, MAX_W = 0.1, 0.2            # safety.max_linear_speed, safety.max_angular_speed
SLACK = 0.5                        # transport + scheduling allowance on top of a declared time
RATE = 500.0                       # Hz, every input
# Running before the injection: in the first ~0.5 s after the node starts its
# best-effort pose readers lost messages now and then (the one bad message
# never arrived, or ee_pose went stale for 250 ms: about 1 run in 6 with 0.1 s;
# none in 8 with 1 s).
SETTLE = 1.0

GOAL = dict(mode=0, approach=False, x_d=0.2, theta_d=0.3, f_d=-1.25, duration=60.0)
RECOVERY_S = 3.0                   # the recovery goal's duration [s]: it must succeed
NS, NAME = "/faults", "compliant_pivot"
PRIV = f"{NS}/{NAME}"


def twist_values(t):
    v = t.twist
    return (v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y, v.angular.z)


def is_zero(t):
    return all(c == 0.0 for c in twist_values(t))


def norms(t):
    c = twist_values(t)
    return math.sqrt(sum(x * x for x in c[:3])), math.sqrt(sum(x * x for x in c[3:]))


def plant():
    """The static in-contact plant: ee pose, surface pose, sensor wrench (sensor frame),
    the ee rotation and the true state."""
    sim = MockPR2Physics(PhysicsParams(noise_force=0.0, noise_torque=0.0, lag_tau=0.0, arm_stiffness=0.0))
    sim.set_planar_ee(0.25, 0.08, 1.2)
    assert sim.state.in_contact and sim.state.f_c < -1.0, sim.state
    return sim.ee_pose(), sim.surface_pose(), sim.sensor_wrench(noisy=False), sim.ee_rotation(), sim.state


@dataclass
class Mod:
    """A change of one input's messages: ``fn(msg, feeder)`` edits the message
    (returns False to not publish it), for ``count`` messages, or ``duration``
    seconds, or (both None) until cleared."""
    fn: Callable
    count: Optional[int] = None
    duration: Optional[float] = None
    gap: float = 0.0                   # after the ``count`` messages, none for this long [s]
    first: Optional[float] = None      # time.monotonic() of the first changed message
    last: Optional[float] = None       # ... of the last
    n: int = 0

    def active(self, now):
        if self.count is not None:
            return self.n < self.count
        if self.duration is not None:
            return self.first is None or now - self.first < self.duration
        return True


class Robot(Peer):
    """The robot side: the feeder of the static plant and the recorder of the twists."""

    __test__ = False

    def __init__(self, domain):
        super().__init__("fault_robot", domain)
        self.twists = self.record(TwistStamped, f"{PRIV}/cmd_twist", reliable_qos(10))
        n = self.node
        self.pubs = {
            "wrench": n.create_publisher(WrenchStamped, f"{PRIV}/wrench", sensor_qos(10)),
            "ee": n.create_publisher(PoseStamped, f"{PRIV}/ee_pose", sensor_qos(10)),
            "surface": n.create_publisher(PoseStamped, f"{PRIV}/surface_pose", sensor_qos(10)),
        }
        self.action = self.action_client(Manipulate, f"{PRIV}/manipulate")
        (pe, qe), (ps, qs), w, self.R_ee, self.truth = plant()
        self.base = {"ee": (pe, qe), "surface": (ps, qs), "wrench": w}
        self.mods = {}
        self.mod_lock = threading.Lock()
        self.prev_stamp = None           # (sec, nanosec) of the last wrench published
        self.feeding = threading.Event()
        self.thread = None

    # --- messages of the plant -----------------------------------------------------------

    def _pose(self, which, stamp):
        (p, q) = self.base[which]
        m = PoseStamped()
        m.header.stamp = stamp
        m.header.frame_id = "base_link"
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
        (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
         m.pose.orientation.w) = (float(v) for v in q)
        return m

    def _wrench(self, stamp):
        w = self.base["wrench"]
        m = WrenchStamped()
        m.header.stamp = stamp
        m.header.frame_id = "l_force_torque_link"
        m.wrench.force.x, m.wrench.force.y, m.wrench.force.z = (float(v) for v in w[:3])
        m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z = (float(v) for v in w[3:])
        return m

    # --- feeding --------------------------------------------------------------------------

    def start_feeding(self):
        self.feeding.set()
        self.thread = threading.Thread(target=self._feed, name="feeder", daemon=True)
        self.thread.start()

    def _feed(self):
        period = 1.0 / RATE
        t_next = time.monotonic()
        while self.feeding.is_set():
            stamp = self.node.get_clock().now().to_msg()
            for which in ("wrench", "ee", "surface"):
                msg = self._wrench(stamp) if which == "wrench" else self._pose(which, stamp)
                now = time.monotonic()
                with self.mod_lock:
                    mod = self.mods.get(which)
                    publish = True
                    if mod is not None:
                        if mod.active(now):
                            publish = mod.fn(msg, self) is not False
                            mod.n += 1
                            mod.first = now if mod.first is None else mod.first
                            mod.last = now
                        elif now - mod.last < mod.gap:
                            publish = False
                        else:
                            del self.mods[which]
                if publish:
                    self.pubs[which].publish(msg)
                    if which == "wrench":
                        self.prev_stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                t_next = time.monotonic()

    def inject(self, which, mod):
        with self.mod_lock:
            self.mods[which] = mod
        return mod

    def clear(self, which):
        with self.mod_lock:
            self.mods.pop(which, None)

    # --- goals and twists -----------------------------------------------------------------

    def goal(self, **fields):
        return send_goal(self.action, manipulate_goal(**{**GOAL, **fields}), 10.0)

    def goal_accepted(self, timeout=15.0, **fields):
        """A regulation goal accepted (retried while the estimator initialises or a fault clears)."""
        box = []

        def try_goal():
            run = self.goal(**fields)
            if run.accepted:
                box.append(run)
                return True
            return False
        wait_for(try_goal, timeout, "a regulation goal accepted", step=0.2)
        return box[0]

    def twists_since(self, t):
        return self.since(self.twists, t)

    def wait_nonzero_twist(self, since, timeout=10.0):
        return wait_for(lambda: next((ts for ts, m in self.twists_since(since) if not is_zero(m)), None),
                        timeout, "a non-zero twist")

    def close(self):
        self.feeding.clear()
        if self.thread:
            self.thread.join(timeout=2)
        super().close()


@pytest.fixture
def robot(node_binary, ros_domain):
    """(node, robot): a fresh node on this test's domain and the feeding robot."""
    peer = Robot(ros_domain)
    node = start_node(node_binary, ("-r", f"__ns:={NS}"), LOOSE)
    peer.start_feeding()
    try:
        wait_for(lambda: peer.twists, 20, "a first twist from the node")
        peer.wait_matched(*peer.pubs.values(), timeout=15, what="the node's subscriptions")
        yield node, peer
    finally:
        node.stop()
        peer.close()
        print(f"--- node output (rc={node.returncode}) ---\n{node.output()[-6000:]}")


def check_limits(peer):
    """(a): every twist of the run finite and within the speed bounds; the largest norms."""
    twists = peer.since(peer.twists, float("-inf"))
    assert twists
    worst_v = worst_w = 0.0
    for _, m in twists:
        c = twist_values(m)
        assert all(math.isfinite(x) for x in c), f"non-finite twist {c}"
        v, w = norms(m)
        assert v <= MAX_V * (1 + 1e-9) and w <= MAX_W * (1 + 1e-9), f"twist above the limits: |v| {v}, |w| {w}"
        worst_v, worst_w = max(worst_v, v), max(worst_w, w)
    return worst_v, worst_w


# --- the injections ---------------------------------------------------------------------------
#
# A pose is checked for a jump when a sample is formed (at every wrench), with
# the latest pose of each input: a pose message followed within a wrench period
# by the next is never used, nor checked.  So a one-message pose fault is
# followed by GAP without that input (far below its timeout): the samples of
# that time use it.
GAP = 0.02

# ---------------------------------------------------------------------------

def set_pos_y(value):
    def fn(m, robot):
        m.pose.position.y = value
    return fn


def ee_out_of_plane(m, robot):
    z = robot.R_ee[:, 2]      # the tool z axis in the base frame
    m.pose.position.x += 0.5 * float(z[0])
    m.pose.position.y += 0.5 * float(z[1])
    m.pose.position.z += 0.5 * float(z[2])


def ee_nan(m, robot):
    m.pose.position.x = float("nan")


def big_force(m, robot):
    m.wrench.force.x = 1e4


def stamp_sec_max(m, robot):
    m.header.stamp.sec = 2**31 - 1


def stamp_ahead(m, robot):
    m.header.stamp.sec += 3600


def stamp_back(m, robot):
    ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - 500_000_000
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)


def stamp_repeat(m, robot):
    if robot.prev_stamp is not None:
        m.header.stamp.sec, m.header.stamp.nanosec = robot.prev_stamp


def drop(m, robot):
    return False


@dataclass
class Row:
    which: str                 # "wrench", "ee", "surface"
    fn: Callable
    reason: str                # a substring of the result message
    count: Optional[int] = None
    duration: Optional[float] = None
    gap: float = 0.0
    hold: float = 0.3          # a persistent fault: how long it stays before it is cleared
    bound: float = 0.0         # declared time to the zero twist [s] (plus SLACK)


FAULTS = {
    "ee_y_1e300": Row("ee", set_pos_y(1e300), "beyond safety.max_distance", count=1, gap=GAP),
    "surface_y_1e300": Row("surface", set_pos_y(1e300), "beyond safety.max_distance", count=1, gap=GAP),
    "ee_jump_out_of_plane": Row("ee", ee_out_of_plane, "ee_pose jumped", hold=0.3),
    "force_1e4": Row("wrench", big_force, "force limit", duration=0.5),
    "ee_nan": Row("ee", ee_nan, "ee_pose message rejected", count=1, gap=GAP),
    "stamp_sec_max": Row("wrench", stamp_sec_max, "bad stamp", count=1),
    "stamps_1h_ahead": Row("wrench", stamp_ahead, "bad stamp", duration=0.2),
    "stamp_backwards": Row("wrench", stamp_back, "bad stamp: not after the previous sample", count=1),
    "stamp_repeated": Row("wrench", stamp_repeat, "bad stamp: not after the previous sample", count=1),
    "wrench_stale": Row("wrench", drop, "wrench stale", duration=0.3, bound=TIMEOUTS["wrench"]),
}

OUTCOMES = {}


@pytest.mark.parametrize("name", list(FAULTS))
def test_fault(robot, name):
    node, peer = robot
    row = FAULTS[name]
    run = peer.goal_accepted()
    peer.wait_nonzero_twist(time.monotonic() - 0.5)
    time.sleep(SETTLE)
    mod = peer.inject(row.which, Mod(row.fn, row.count, row.duration, row.gap))
    t_inj = wait_for(lambda: mod.first, 5, "the first faulty message")
    if row.count is None and row.duration is None:
        time.sleep(row.hold)
    # (b) a zero twist after the first faulty message.
    bound = row.bound + SLACK
    try:
        t_zero = wait_for(lambda: next((ts for ts, m in peer.twists_since(t_inj) if is_zero(m)), None),
                          bound + 5, "a zero twist after the injection")
    except AssertionError:
        around = [(round(ts - t_inj, 4), round(norms(m)[0], 5)) for ts, m in peer.twists_since(t_inj - 0.02)
                  if ts < t_inj + 0.1]
        raise AssertionError(f"no zero twist after the injection ({row}); the twists of -20..100 ms "
                             f"(s after the injection, |v|): {around}; injected messages {mod.n}") from None
    # (c) the goal aborted, with the fault's text.
    res = run.result(timeout=10)
    msg = res.result.message
    if row.count is None and row.duration is None:
        peer.clear(row.which)         # back to the plant (one more jump: a one-sample fault)
        time.sleep(0.1)               # ... published before the next goal
    else:
        wait_for(lambda: not mod.active(time.monotonic()) and time.monotonic() - mod.last >= mod.gap, 5,
                 "the end of the injection")
    t_end = time.monotonic()
    moving = [(ts - t_inj, norms(m)) for ts, m in peer.twists_since(t_zero) if ts < t_end and not is_zero(m)]
    OUTCOMES[name] = dict(zero_after=t_zero - t_inj, result=msg, status=res.status, moving_during=len(moving))
    assert res.status == GoalStatus.STATUS_ABORTED, (res.status, msg)
    assert msg.startswith("aborted: ") and row.reason in msg, msg
    assert t_zero - t_inj <= bound, f"zero twist {t_zero - t_inj:.3f} s after the injection (bound {bound})"
    # The robot stays stopped while the fault stands.
    assert not moving, f"non-zero twists after the zero twist, during the fault: {moving[:5]}"
    # (d) the fault gone: a new goal in the same node accepted, moving, and
    # it succeeds with the estimate within 2 mm and 0.01 rad of the plant's
    # truth (the estimate re-initialised from the samples after the fault).
    t_clear = time.monotonic()
    run2 = peer.goal_accepted(duration=RECOVERY_S)
    peer.wait_nonzero_twist(t_clear)
    OUTCOMES[name]["regoal_after"] = time.monotonic() - t_clear
    res2 = run2.result(timeout=RECOVERY_S + 10)
    final = res2.result.final_state
    err = (final.x_c - peer.truth.x_c, final.theta_c - peer.truth.theta_c)
    OUTCOMES[name]["recovery"] = (res2.status, res2.result.message, err)
    # (a) the whole run.
    OUTCOMES[name]["max_v"], OUTCOMES[name]["max_w"] = check_limits(peer)
    print(f"OUTCOME {name}: {OUTCOMES[name]}")
    assert res2.status == GoalStatus.STATUS_SUCCEEDED and res2.result.success, res2.result.message
    assert abs(err[0]) < 0.002 and abs(err[1]) < 0.01, err


REFUSED = [
    (dict(x_d=1e300), "m is outside safety.x_range"),   # Rust prints 1e300 in full
    (dict(f_d=-1e4), "f_d -10000 N must be negative"),
    (dict(duration=1e300), "s is longer than safety.max_duration"),
]


def test_refused_goals(robot):
    node, peer = robot
    # The estimator initialised: a good goal would run (then cancelled).
    run = peer.goal_accepted()
    peer.wait_nonzero_twist(time.monotonic() - 0.5)
    run.cancel()
    assert run.result(timeout=10).status == GoalStatus.STATUS_CANCELED
    time.sleep(0.3)
    for fields, reason in REFUSED:
        t0 = time.monotonic()
        before = node.output()
        r = peer.goal(**fields)
        assert not r.accepted, fields
        wait_for(lambda: reason in node.output()[len(before) - 200:], 5, f"the refusal reason {reason!r} in the log")
        time.sleep(0.3)
        moved = [m for ts, m in peer.twists_since(t0) if not is_zero(m)]
        assert not moved, f"{fields}: motion after a refused goal: {twist_values(moved[0])}"
        assert peer.twists_since(t0 + 0.1), "no twists after the refused goal"
        print(f"OUTCOME refused {fields}: {reason}")
    check_limits(peer)


def test_a_wrong_angle_axis_is_refused_at_first_contact(node_binary, ros_domain):
    """Issue "an estimator that knows when it is wrong", through real DDS: the
    node told the wrong tool axis (x, the old default: theta_e off by pi)
    initialises from the first in-contact samples, its first-contact check
    fails (the object angle the contact implies is pi from the tool's), and every goal is
    refused with the reason naming end_effector.angle_axis; no twist but zero."""
    peer = Robot(ros_domain)
    params = LOOSE + ["end_effector.angle_axis:=x"]
    node = start_node(node_binary, ("-r", f"__ns:={NS}"), params)
    peer.start_feeding()
    try:
        wait_for(lambda: peer.twists, 20, "a first twist from the node")
        peer.wait_matched(*peer.pubs.values(), timeout=15, what="the node's subscriptions")
        t0 = time.monotonic()
        reason = "first contact: the object angle"

        def refused_with_reason():
            r = peer.goal()
            assert not r.accepted, "a goal accepted with the wrong angle axis"
            return reason in node.output()
        wait_for(refused_with_reason, 15, "a goal refused at first contact", step=0.3)
        assert "end_effector.angle_axis" in node.output()
        for _ in range(3):
            assert not peer.goal().accepted
        # The refusals can all come within 0.1 s of t0 (the estimate was in
        # before it): give the twists the time the check below looks at.
        wait_for(lambda: peer.twists_since(t0 + 0.1), 5, "twists while refusing")
        moved = [m for ts, m in peer.twists_since(t0) if not is_zero(m)]
        assert not moved, f"motion: {twist_values(moved[0])}"
    finally:
        node.stop()
        peer.close()
        print(f"--- node output (rc={node.returncode}) ---\n{node.output()[-3000:]}")
