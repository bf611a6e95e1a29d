#!/usr/bin/env python3
"""Mock PR2 for compliant_pivot: a ROS 2 (rclpy) node standing in for the
robot, its wrist force/torque sensor, the table's AprilTag detector and the
ground truth, driven by the quasi-static physics of
``scripts/mock_pr2/physics.py``.

Run (with the venv of scripts/setup_venv.sh)::

    .venv/bin/python scripts/mock_pr2_node.py [--config config/mock_pr2.yaml]
        [--profile paper|hard|ideal] [--set section.key=value ...]
        [--initial-planar xe,ye,theta_e | --initial-ee x,y,z[,qx,qy,qz,qw]]
        [--duration S] [--seed N] [--stop-wrench-after S] [--print-config]
        [--ros-args -r from:=to ...]

Exit status 0 after ``--duration`` or on SIGINT/SIGTERM (the achieved rates
are printed on exit); 2 for a bad argument or configuration (the message
names the key).

Topics (names are the ``node.*_topic`` parameters; remappable with
``--ros-args -r``)
---------------------------------------------------------------------------
Published:

================================  ==============================  ===================================
``/pr2/l_wrist_ft``               geometry_msgs/WrenchStamped     F/T reading, frame
                                                                  ``l_force_torque_link``, 1 kHz,
                                                                  sensor QoS (best effort, keep last 10)
``/pr2/l_gripper_tool_pose``      geometry_msgs/PoseStamped       ee (``l_gripper_tool_frame``) pose in
                                                                  ``base_link``, ``node.pose_rate``
                                                                  (1 kHz), sensor QoS
``/pr2/table_tag_pose``           geometry_msgs/PoseStamped       surface tag pose in ``base_link``,
                                                                  20 Hz, ~1 mm / 2 mrad jitter, sensor QoS
``/tf``                           tf2_msgs/TFMessage              base_link -> l_gripper_tool_frame with
                                                                  each ee pose, base_link -> table_tag
                                                                  with each tag pose (reliable, depth 100)
``/tf_static``                    tf2_msgs/TFMessage              l_gripper_tool_frame ->
                                                                  l_force_torque_link (reliable,
                                                                  transient local)
``/pr2/ground_truth``             compliant_pivot_msgs/           true contact state with every
                                  GroundTruth                     ``node.ground_truth_every``-th wrench
                                                                  sample, same stamp, frame table_tag
                                                                  (reliable, depth 100).  Evaluation only.
================================  ==============================  ===================================

Subscribed: ``/pr2/l_arm_twist`` (geometry_msgs/TwistStamped, reliable,
depth 10): the twist of the ee origin (linear velocity of the
``l_gripper_tool_frame`` origin, angular velocity), expressed in
``header.frame_id`` = ``base_link`` (or empty) or ``l_gripper_tool_frame``
(the ee frame).  Other frames and non-finite commands are ignored (treated
as zero, warned once).  ``node.consumer_delay`` / ``node.consumer_rate``
model the arm controller that consumes the twist (mock_pr2/consumer.py).
A command older than ``node.cmd_timeout`` (0.1 s, by
arrival time) counts as zero, like a real arm controller's watchdog.

Stamps are the node clock (system time) at the physics step; the ground
truth of a sample carries the wrench's stamp.

Timing
------
The 1 kHz loop runs on the main thread, paced to absolute deadlines
(``time.perf_counter`` + sleep), doing only physics and publishing; the
physics step uses the measured wall-clock interval (clamped to
``node.max_dt``).  The twist subscription is served by its own executor in a
second thread (docs/design.md section 9: a subscriber competing with the 1 kHz
loop loses samples).  On exit the node prints the achieved loop and wrench
rates and the loop's period jitter.

Parameters
----------
``config/mock_pr2.yaml`` (sections ``physics`` = ``PhysicsParams`` of
mock_pr2/params.py, ``node`` = ``NodeParams`` of mock_pr2/node_params.py, and ``profiles``), overridden by
``--profile`` and ``--set``.  Faults for tests (``node.*``): ``drop_wrench``,
``drop_ee_pose``, ``drop_tag_pose`` (probability per sample),
``delay_wrench``, ``delay_ee_pose``, ``delay_tag_pose`` (seconds between the
stamp and the publication), ``stop_wrench_after`` (seconds; also
``--stop-wrench-after``), ``nan_probability`` (per wrench sample, one
component becomes NaN).

Physics (details and signs in physics.py)
-----------------------------------------
Surface frame o, t, n (out of the surface), k = t x n; grasp point pe = ee
origin (+ offset); theta_e the in-plane angle of the ee x axis.  A rigid bar
of length L hangs from the grasp axis at theta_c (tip at pe - L[cos, sin]),
on a torsional spring tau = K0 d (1 + c3 d^2), d = theta_c - theta_e +
theta_0.  With the tip on the surface: sin theta_c = ye/L, and the massless
bar's moment balance tau(d) = -dx N + ye f_t with Coulomb friction
f_t = -mu N tanh(v/v_s) gives N = -tau/(dx + mu ye s); f_c = -N.  The arm
follows the commanded twist through a first-order lag and deflects by F/K.
The sensor reports the contact wrench moved to its origin
(M_s = M_g + d x F), in its frame, with sign, bias, optional tool gravity
and white noise (0.13 N, 0.007 N m per sample, from the real PR2 recording).

What the estimator does not model (and this mock does): the stiffening
spring (c3), the grasp rest offset theta_0, tangential friction, the arm's
velocity lag and deflection under load (the pose it reports is the actual,
deflected one, encoder-accurate), tag jitter, sensor noise correlated at the
sensor origin, optional bias / gravity / opposite sign, drops, delays, NaNs.
Not modelled here: dynamics (inertia, impacts: contact onset is quasi-static),
the bar's own weight, slip of the object in the grasp, out-of-plane bar
motion, sticking friction (the tip slides as the kinematics dictate), and
the PR2's real joint-level controller.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import sys
import threading
import time
from collections import deque
from typing import List, Optional

import numpy as np

from mock_pr2.cli import check_rates, parse_args, summary
from mock_pr2.config import ConfigError
from mock_pr2.consumer import Consumer
from mock_pr2.node_params import NodeParams
from mock_pr2.physics import MockPR2Physics, quat_multiply, rotvec_to_quat

# Lock-step: wall seconds of /clock at the start time after the peer is
# matched, before the first step (the other side's discovery of the mock).
LOCKSTEP_GRACE = 0.5


# ---------------------------------------------------------------------------
# The node

class MockPR2:
    def __init__(self, phys_params, node_params: NodeParams, ros_args: List[str], seed: Optional[int]):
        from geometry_msgs.msg import PoseStamped, TransformStamped, TwistStamped, WrenchStamped
        from tf2_msgs.msg import TFMessage
        from compliant_pivot_msgs.msg import GroundTruth
        from cp_ros.peer import Peer, latched_qos, reliable_qos, sensor_qos

        self.P = node_params
        self.M = dict(PoseStamped=PoseStamped, TransformStamped=TransformStamped,
                      WrenchStamped=WrenchStamped, TFMessage=TFMessage, GroundTruth=GroundTruth)
        self.sim = MockPR2Physics(phys_params)
        self.consumer = Consumer(node_params.consumer_delay, node_params.consumer_rate)
        # Separate stream for the node's own draws (jitter, faults), so that
        # changing a fault does not change the physics noise.
        self.rng = np.random.default_rng(None if seed is None else seed + 1)

        # The twist subscription is served by the Peer's executor thread
        # (docs/design.md section 9: a subscriber competing with the 1 kHz loop
        # loses samples); the loop publishes from the main thread.
        self.stop_event = threading.Event()
        self.peer = Peer("mock_pr2", args=["mock_pr2"] + ros_args, spin_timeout=0.05)
        self.node = self.peer.node
        self.log = self.node.get_logger()
        self.clock = self.node.get_clock()

        reliable10 = reliable_qos(10)
        reliable100 = reliable_qos(100)
        # Lock-step: the sensor streams are reliable (a best-effort reader,
        # as the node's inputs are, matches a reliable writer; a reliable
        # reader, as a test's, then loses nothing), so that nothing is lost
        # on the writer's side; the twist wait detects a wrench the node did
        # not process.  Real time: sensor QoS (best effort), as a driver.
        sensor = reliable_qos(10) if node_params.lockstep else sensor_qos(10)
        P = node_params
        n = self.node
        self.pub_clock = None
        if P.lockstep:
            from rosgraph_msgs.msg import Clock
            self.M["Clock"] = Clock
            self.pub_clock = n.create_publisher(Clock, P.clock_topic, reliable10)
        self.pub_wrench = n.create_publisher(WrenchStamped, P.wrench_topic, sensor)
        self.pub_pose = n.create_publisher(PoseStamped, P.ee_pose_topic, sensor)
        self.pub_tag = n.create_publisher(PoseStamped, P.tag_pose_topic, sensor)
        self.pub_gt = n.create_publisher(GroundTruth, P.ground_truth_topic, reliable100)
        self.pub_tf = n.create_publisher(TFMessage, "/tf", reliable100) if P.publish_tf else None
        self.pub_tf_static = n.create_publisher(TFMessage, "/tf_static", latched_qos(1)) if P.publish_tf else None

        # Command state, written by the subscription thread.
        self._cmd_lock = threading.Lock()
        self._cmd = np.zeros(6)
        self._cmd_frame = "base"
        self._cmd_arrival = -math.inf
        self._warned = set()
        self.cmd_count = 0
        # Lock-step: the wrench stamp (ns) whose twist the loop waits for,
        # whether it came, and the sim time of the step (a command's arrival).
        self._cond = threading.Condition(self._cmd_lock)
        self._await_ns: Optional[int] = None
        self._got_await = False
        self._sim_now = 0.0
        self._gate_until_ns: Optional[int] = None
        self.pub_paused = None
        if P.lockstep and P.gate:
            from rosgraph_msgs.msg import Clock
            n.create_subscription(Clock, P.gate_topic, self._on_gate, latched_qos(1))
            self.pub_paused = n.create_publisher(Clock, P.paused_topic, latched_qos(1))
        self.twist_sub = n.create_subscription(TwistStamped, P.twist_topic, self._on_twist, reliable10)

        self._sim_start_ns = int(round(P.sim_start * 1e9))
        self._delayed: deque = deque()
        self.counts = dict(loop=0, wrench=0, pose=0, tag=0, gt=0, dropped=0, overruns=0,
                           step_timeouts=0, late_twists=0, other_twists=0)

        # Pre-built messages (publish serialises, so reuse is safe when
        # nothing is delayed).
        self._msg_wrench = WrenchStamped()
        self._msg_wrench.header.frame_id = P.sensor_frame
        self._msg_pose = PoseStamped()
        self._msg_pose.header.frame_id = P.base_frame
        self._msg_gt = GroundTruth()
        self._msg_gt.header.frame_id = P.tag_frame
        self._tf_ee = TransformStamped()
        self._tf_ee.header.frame_id = P.base_frame
        self._tf_ee.child_frame_id = P.ee_frame
        self._msg_tf_ee = TFMessage(transforms=[self._tf_ee])

    # ---- twist subscription (the Peer's thread) -------------------------------
    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.log.warning(text)

    def _on_gate(self, msg):
        with self._cond:
            self._gate_until_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
            self._cond.notify_all()

    def _on_twist(self, msg):
        frame_id = msg.header.frame_id
        if frame_id in ("", self.P.base_frame):
            frame = "base"
        elif frame_id == self.P.ee_frame:
            frame = "ee"
        else:
            frame = None
            self._warn_once(("frame", frame_id),
                            f"twist in frame {frame_id!r} ignored (accepted: {self.P.base_frame!r}, "
                            f"{self.P.ee_frame!r})")
        v = msg.twist.linear
        w = msg.twist.angular
        cmd = np.array([v.x, v.y, v.z, w.x, w.y, w.z], dtype=float)
        if not np.all(np.isfinite(cmd)):
            self._warn_once("nan", "non-finite twist command ignored (treated as zero)")
            cmd = np.zeros(6)
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        # One critical section (self._cond shares self._cmd_lock): in
        # lock-step the command is in place before the step is released, or
        # the loop could read the previous one.
        with self._cond:
            self.cmd_count += 1
            if self.P.lockstep:
                # The step's twist: matched on its stamp (the step's wrench
                # stamp), whatever its frame, so any answer releases the
                # step.  Only the first twist of that stamp drives the next
                # step's physics: another twist (a heartbeat, a stop's zero,
                # a second one of the stamp) can arrive before or after the
                # loop reads the command, which would make runs differ; after
                # a stop or a fault the node's answer to the next wrench is
                # zero anyway.
                step_answer = False
                if self._await_ns is not None:
                    if ns == self._await_ns and not self._got_await:
                        self._got_await = True
                        step_answer = True
                        self._cond.notify_all()
                    elif self._sim_start_ns < ns < self._await_ns:
                        self.counts["late_twists"] += 1
                if not step_answer:
                    self.counts["other_twists"] += 1
                    return
            if frame is None:
                return
            self._cmd = cmd
            self._cmd_frame = frame
            # Arrival on the mock's clock: the sim time of the step waiting
            # for it in lock-step, else the wall clock.
            self._cmd_arrival = self._sim_now if self.P.lockstep else time.perf_counter()

    def command(self, now: float):
        with self._cmd_lock:
            if now - self._cmd_arrival > self.P.cmd_timeout:
                return None, "base"
            return self._cmd, self._cmd_frame

    # ---- message filling ---------------------------------------------------
    @staticmethod
    def _set_pose(pose, p, q):
        pose.position.x, pose.position.y, pose.position.z = float(p[0]), float(p[1]), float(p[2])
        o = pose.orientation
        o.x, o.y, o.z, o.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])

    @staticmethod
    def _set_transform(tf, p, q):
        t = tf.transform.translation
        t.x, t.y, t.z = float(p[0]), float(p[1]), float(p[2])
        r = tf.transform.rotation
        r.x, r.y, r.z, r.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])

    def _publish(self, pub, msg, delay: float, now: float):
        if delay > 0.0:
            self._delayed.append((now + delay, pub, msg))
        else:
            pub.publish(msg)

    def _flush_delayed(self, now: float):
        q = self._delayed
        while q and q[0][0] <= now:
            _, pub, msg = q.popleft()
            pub.publish(msg)

    def _publish_static_tf(self):
        if self.pub_tf_static is None:
            return
        tf = self.M["TransformStamped"]()
        tf.header.stamp = self._stamp_msg(self._sim_start_ns) if self.P.lockstep else self.clock.now().to_msg()
        tf.header.frame_id = self.P.ee_frame
        tf.child_frame_id = self.P.sensor_frame
        t, q = self.sim.sensor_pose_in_ee()
        self._set_transform(tf, t, q)
        self.pub_tf_static.publish(self.M["TFMessage"](transforms=[tf]))

    @staticmethod
    def _stamp_msg(ns: int):
        from builtin_interfaces.msg import Time
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def _publish_sample(self, k: int, now: float, t_run: float, tag_due: bool, stamp=None) -> bool:
        """Publish step ``k``'s samples: ee pose (+ /tf), tag pose (+ /tf),
        then the wrench, then the ground truth (poses first: the node
        processes a wrench at once, with the poses it has).  Returns whether
        a wrench was published."""
        P, sim, M, rng = self.P, self.sim, self.M, self.rng
        if stamp is None:
            stamp = self.clock.now().to_msg()
        fresh = P.delay_wrench > 0 or P.delay_ee_pose > 0
        wrench_sent = False

        # Ee pose (+ /tf).
        if k % self._pose_div == 0:
            if P.drop_ee_pose > 0 and rng.random() < P.drop_ee_pose:
                self.counts["dropped"] += 1
            else:
                p, q = sim.ee_pose()
                if P.ee_pose_noise > 0:
                    p = p + rng.normal(0.0, P.ee_pose_noise, 3)
                msg = M["PoseStamped"]() if fresh else self._msg_pose
                msg.header.stamp = stamp
                msg.header.frame_id = P.base_frame
                self._set_pose(msg.pose, p, q)
                self._publish(self.pub_pose, msg, P.delay_ee_pose, now)
                if self.pub_tf is not None:
                    if fresh:
                        tf = M["TransformStamped"]()
                        tf.header.frame_id, tf.child_frame_id = P.base_frame, P.ee_frame
                        tfm = M["TFMessage"](transforms=[tf])
                    else:
                        tf, tfm = self._tf_ee, self._msg_tf_ee
                    tf.header.stamp = stamp
                    self._set_transform(tf, p, q)
                    self._publish(self.pub_tf, tfm, P.delay_ee_pose, now)
                self.counts["pose"] += 1

        # Tag pose (+ /tf), with jitter.
        if tag_due:
            if P.drop_tag_pose > 0 and rng.random() < P.drop_tag_pose:
                self.counts["dropped"] += 1
            else:
                o, q = sim.surface_pose()
                if P.tag_jitter_position > 0:
                    o = o + rng.normal(0.0, P.tag_jitter_position, 3)
                if P.tag_jitter_angle > 0:
                    q = quat_multiply(rotvec_to_quat(rng.normal(0.0, P.tag_jitter_angle, 3)), q)
                msg = M["PoseStamped"]()
                msg.header.stamp = stamp
                msg.header.frame_id = P.base_frame
                self._set_pose(msg.pose, o, q)
                self._publish(self.pub_tag, msg, P.delay_tag_pose, now)
                if self.pub_tf is not None:
                    tf = M["TransformStamped"]()
                    tf.header.stamp = stamp
                    tf.header.frame_id, tf.child_frame_id = P.base_frame, P.tag_frame
                    self._set_transform(tf, o, q)
                    self._publish(self.pub_tf, M["TFMessage"](transforms=[tf]), P.delay_tag_pose, now)
                self.counts["tag"] += 1

        # Wrench.
        stopped = P.stop_wrench_after is not None and t_run >= P.stop_wrench_after
        if not stopped:
            if P.drop_wrench > 0 and rng.random() < P.drop_wrench:
                self.counts["dropped"] += 1
            else:
                w = sim.sensor_wrench()
                if P.nan_probability > 0 and rng.random() < P.nan_probability:
                    w[int(rng.integers(6))] = math.nan
                msg = M["WrenchStamped"]() if P.delay_wrench > 0 else self._msg_wrench
                msg.header.stamp = stamp
                msg.header.frame_id = P.sensor_frame
                f, m = msg.wrench.force, msg.wrench.torque
                f.x, f.y, f.z = float(w[0]), float(w[1]), float(w[2])
                m.x, m.y, m.z = float(w[3]), float(w[4]), float(w[5])
                self._publish(self.pub_wrench, msg, P.delay_wrench, now)
                self.counts["wrench"] += 1
                wrench_sent = True

        # Ground truth, with the wrench's stamp (published on time: evaluation only).
        if k % P.ground_truth_every == 0:
            s = sim.true_state()
            g = self._msg_gt
            g.header.stamp = stamp
            g.in_contact = bool(s.in_contact)
            g.x_c, g.theta_c, g.f_c, g.k_s = float(s.x_c), float(s.theta_c), float(s.f_c), float(s.k_s)
            g.x_e, g.y_e, g.theta_e = float(s.x_e), float(s.y_e), float(s.theta_e)
            g.deflection = float(s.deflection)
            self.pub_gt.publish(g)
            self.counts["gt"] += 1

        self._flush_delayed(now)
        return wrench_sent

    # ---- main loop -----------------------------------------------------------
    def run(self, duration: Optional[float]) -> dict:
        P = self.P
        period = 1.0 / P.loop_rate
        self._pose_div = max(1, int(round(P.loop_rate / P.pose_rate)))
        tag_period = 1.0 / P.tag_rate
        self._publish_static_tf()
        self.log.info(f"mock PR2 up: {P.loop_rate:g} Hz wrench on {P.wrench_topic}, ee pose every "
                      f"{self._pose_div} sample(s), tag {P.tag_rate:g} Hz, twist on {P.twist_topic}")
        t0 = time.perf_counter()
        base = t0
        last = t0
        next_tag = t0
        next_status = t0 + P.status_period if P.status_period > 0 else math.inf
        k = 0
        intervals = []          # loop periods, for jitter statistics
        prev_iter = None
        while not self.stop_event.is_set():
            k += 1
            deadline = base + k * period
            now = time.perf_counter()
            if deadline > now:
                time.sleep(deadline - now)
            elif now - deadline > 0.05:
                # Far behind (a stall): start a new schedule instead of bursting.
                self.counts["overruns"] += 1
                base = now - k * period
            now = time.perf_counter()
            t_run = now - t0
            if duration is not None and t_run >= duration:
                break
            if prev_iter is not None and len(intervals) < 2_000_000:
                intervals.append(now - prev_iter)
            prev_iter = now
            dt = min(now - last, P.max_dt)
            last = now
            cmd, frame = self.consumer.take(now, self.command(now))
            self.sim.step(dt, cmd if cmd is not None else np.zeros(6), frame)
            tag_due = now >= next_tag
            if tag_due:
                next_tag += tag_period
                if next_tag < now:
                    next_tag = now + tag_period
            self._publish_sample(k, now, t_run, tag_due)
            self.counts["loop"] += 1
            if now >= next_status:
                next_status += P.status_period
                s = self.sim.true_state()
                print(f"mock_pr2: t={t_run:.1f}s contact={s.in_contact} x_c={s.x_c:.4f} "
                      f"theta_c={s.theta_c:.3f} f_c={s.f_c:.3f} y_e={s.y_e:.4f} theta_e={s.theta_e:.3f}",
                      file=sys.stderr, flush=True)
        elapsed = time.perf_counter() - t0
        iv = np.asarray(intervals) if intervals else np.zeros(1)
        return dict(elapsed=elapsed, loop_rate=self.counts["loop"] / elapsed,
                    wrench_rate=self.counts["wrench"] / elapsed,
                    period_p50=float(np.percentile(iv, 50)), period_p99=float(np.percentile(iv, 99)),
                    period_max=float(iv.max()), commands=self.cmd_count, **self.counts)

    # ---- lock-step loop -------------------------------------------------------
    def _publish_clock(self, ns: int):
        self.pub_clock.publish(self.M["Clock"](clock=self._stamp_msg(ns)))

    def _wait_for_peer(self) -> bool:
        """Before the first step: publish /clock at the start time until a
        reader of the wrench and a writer of the twist are matched and (with
        node.lockstep_handshake) a first twist came: the node publishes an
        idle zero twist once it has a clock, so it has seen /clock at the
        start time and its output rates are phased from it, the same in
        every run; then LOCKSTEP_GRACE s more (the other side's discovery).
        False when stopped meanwhile."""
        P = self.P
        t_log = time.monotonic() + 5.0
        while not self.stop_event.is_set():
            self._publish_clock(self._sim_start_ns)
            if (self.pub_wrench.get_subscription_count() > 0 and self.twist_sub.get_publisher_count() > 0
                    and (not P.lockstep_handshake or self.cmd_count > 0)):
                break
            if time.monotonic() > t_log:
                self.log.info(f"lock-step: waiting for a reader of {P.wrench_topic} and a writer of "
                              f"{P.twist_topic}" + (" and a first twist" if P.lockstep_handshake else ""))
                t_log = time.monotonic() + 5.0
            self.stop_event.wait(0.05)
        deadline = time.monotonic() + LOCKSTEP_GRACE
        while not self.stop_event.is_set() and time.monotonic() < deadline:
            self._publish_clock(self._sim_start_ns)
            self.stop_event.wait(0.05)
        return not self.stop_event.is_set()

    def _wait_gate(self, ns: int) -> bool:
        """Gate: hold until ``ns`` is allowed (announcing the pause once on
        node.paused_topic with the last completed step).  False when stopped."""
        with self._cond:
            if self._gate_until_ns is not None and ns <= self._gate_until_ns:
                return True
        self.pub_paused.publish(self.M["Clock"](clock=self._stamp_msg(ns - self._step_ns)))
        with self._cond:
            while not self.stop_event.is_set():
                if self._gate_until_ns is not None and ns <= self._gate_until_ns:
                    return True
                self._cond.wait(0.1)
        return False

    def run_lockstep(self, duration: Optional[float]) -> dict:
        """Simulated time: step k (k = 1, 2, ...) is at sim time
        node.sim_start + k / loop_rate.  Per step: physics, then /clock,
        the poses due, the wrench, the ground truth; then wait (at most
        node.lockstep_timeout s of wall time: counted and logged when hit)
        for the twist stamped with that wrench's stamp."""
        P = self.P
        self._step_ns = step_ns = int(round(1e9 / P.loop_rate))
        dt = step_ns * 1e-9
        self._pose_div = max(1, int(round(P.loop_rate / P.pose_rate)))
        tag_div = max(1, int(round(P.loop_rate / P.tag_rate)))
        n_steps = None if duration is None else int(round(duration * P.loop_rate))
        t0 = self._sim_start_ns
        self.log.info(f"mock PR2 up in lock-step: sim time from {P.sim_start:g} s on {P.clock_topic}, "
                      f"{step_ns / 1e6:g} ms steps, wrench on {P.wrench_topic}, ee pose every {self._pose_div} "
                      f"step(s), tag every {tag_div}, twist awaited on {P.twist_topic} "
                      f"(at most {P.lockstep_timeout:g} s)" + (f", gated by {P.gate_topic}" if P.gate else ""))
        self._publish_static_tf()
        if not self._wait_for_peer():
            return self._lockstep_stats(time.perf_counter(), 0)
        wall0 = time.perf_counter()
        next_status = P.status_period if P.status_period > 0 else math.inf
        zero = np.zeros(6)
        k = 0
        while not self.stop_event.is_set():
            k += 1
            if n_steps is not None and k > n_steps:
                break
            ns = t0 + k * step_ns
            if P.gate and not self._wait_gate(ns):
                break
            now = ns * 1e-9
            t_run = (ns - t0) * 1e-9
            with self._cond:
                self._sim_now = now
            cmd, frame = self.consumer.take(now, self.command(now))
            self.sim.step(dt, cmd if cmd is not None else zero, frame)
            stamp = self._stamp_msg(ns)
            self.pub_clock.publish(self.M["Clock"](clock=stamp))
            with self._cond:
                self._await_ns, self._got_await = ns, False
            sent = self._publish_sample(k, now, t_run, (k - 1) % tag_div == 0, stamp)
            if sent:
                with self._cond:
                    got = self._cond.wait_for(lambda: self._got_await or self.stop_event.is_set(),
                                              P.lockstep_timeout)
                    got = got and self._got_await
                if not got and not self.stop_event.is_set():
                    self.counts["step_timeouts"] += 1
                    n = self.counts["step_timeouts"]
                    if n <= 10 or n % 100 == 0:
                        self.log.warning(f"lock-step: no twist stamped {ns / 1e9:.3f} (step {k}) within "
                                         f"{P.lockstep_timeout:g} s of wall time; advancing ({n} so far)")
            with self._cond:
                self._await_ns = None
            self.counts["loop"] += 1
            if t_run >= next_status:
                next_status += P.status_period
                s = self.sim.true_state()
                print(f"mock_pr2: t={t_run:.1f}s (sim) contact={s.in_contact} x_c={s.x_c:.4f} "
                      f"theta_c={s.theta_c:.3f} f_c={s.f_c:.3f} y_e={s.y_e:.4f} theta_e={s.theta_e:.3f}",
                      file=sys.stderr, flush=True)
        return self._lockstep_stats(wall0, self.counts["loop"])

    def _lockstep_stats(self, wall0: float, steps: int) -> dict:
        elapsed = max(time.perf_counter() - wall0, 1e-9)
        sim_time = steps / self.P.loop_rate
        return dict(lockstep=True, elapsed=elapsed, sim_time=sim_time, realtime_factor=sim_time / elapsed,
                    steps_per_s=steps / elapsed, commands=self.cmd_count, **self.counts)

    def shutdown(self):
        self.stop_event.set()
        self.peer.close()


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        args, ros_args, cfg, phys, node_params = parse_args(argv, __doc__.split("\n\n")[0])
    except ConfigError as e:
        print(f"mock_pr2_node.py: error: {e}", file=sys.stderr)
        return 2
    if args.print_config:
        import yaml
        out = {"profile": cfg["profile"], "physics": dataclasses.asdict(phys),
               "node": dataclasses.asdict(node_params)}
        print(yaml.safe_dump(out, sort_keys=False), end="")
        return 0

    mock = MockPR2(phys, node_params, ros_args, args.seed)

    def on_signal(signum, _frame):
        mock.stop_event.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        stats = mock.run_lockstep(args.duration) if node_params.lockstep else mock.run(args.duration)
    finally:
        mock.shutdown()
    print(summary(stats, node_params), flush=True)
    if stats.get("lockstep"):
        return 0
    if args.check_rates:
        return 0 if check_rates(stats, node_params) else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
