"""The paper's protocol (DESIGN.md section 10) against the real node and the
mock PR2, through DDS.

One run: a fresh mock PR2 process (fixed seed) at the start pose, bar in
free air; wait until the node's ``~/state`` shows the mock's inputs; call
``~/tare``; send a Manipulate goal (approach first, targets drawn from the
run's seed, ``duration`` seconds); record ``~/state`` and
``/pr2/ground_truth`` until the result; then listen to ``/pr2/l_arm_twist``
for a moment to check that the command is zero; stop the mock.

The node and the mock run once per run by default (run_experiments.py
--node-per experiment keeps one node over an experiment's runs; the EKF then
carries its learnt Ks from run to run).  Children run in their own process groups, are sent SIGTERM
if this process dies (PR_SET_PDEATHSIG), and are stopped by ``Processes``
on exit.  The runner keeps light: it subscribes only to the 100 Hz state
and a 100 Hz ground truth (the mock publishes every 10th sample), and to
the 1 kHz twist only in the short window after each goal.
"""

from __future__ import annotations

import ctypes
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import analysis

REPO = Path(__file__).resolve().parents[2]
VENV_PY = REPO / ".venv" / "bin" / "python"
MOCK = REPO / "scripts" / "mock_pr2.py"
NODE_BIN = REPO / "target" / "release" / "compliant_pivot"
DEFAULT_PARAMS = REPO / "config" / "default.yaml"
RECOMMENDED_PARAMS = REPO / "config" / "recommended.yaml"

NODE_NAME = "compliant_pivot"
PRIV = f"/{NODE_NAME}"

# Start pose (planar, surface frame): grasp point (x_e, y_e) and hand angle.
# The mock's default is (0.25, 0.10, 0.75): the bar hangs at 0.73 rad with
# its tip 2 cm above the table, and the approach to 1 N ends near
# theta_c = 0.30, i.e. with the contact at x_e - L cos(0.30) = x_e - 0.115.
# x_e = 0.315 puts that contact at x = 0.20, the centre of the target range
# 0.2 +- 0.05 m (the table tag is the surface origin).
START_PLANAR = (0.315, 0.10, 0.75)

# Table I ranges (uniform).
TARGET_RANGES = {"x_d": (0.15, 0.25), "theta_d": (0.25, 0.35), "f_d": (-1.45, -1.05)}

GOAL_REGULATE, GOAL_PIVOT = 0, 1

# Input timeouts the node runs with here, instead of its defaults (wrench
# 50 ms, ee pose 100 ms, surface 500 ms, meant for a real 1 kHz robot
# driver): the mock's 1 kHz loop is Python and shares 2 cores with the node,
# the runner and whatever else runs; it stalls now and then for 50-90 ms,
# and a default timeout then aborts the goal ("wrench stale").  Kept below
# estimator.max_dt + 50 ms so a stall never re-initialises the estimator
# silently.  run_experiments.py --node-default-timeouts runs without them.
MACHINE_TIMEOUTS = ("timeouts.wrench:=0.15", "timeouts.ee_pose:=0.25", "timeouts.surface_pose:=0.6")


@dataclass(frozen=True)
class Experiment:
    key: str
    label: str
    mode: str            # "regulation" | "pivoting"
    adapt: bool
    recommended: bool
    paper: str           # the paper's figure (DESIGN.md section 7)

    def param_args(self) -> List[str]:
        args = ["--params-file", str(DEFAULT_PARAMS)]
        if self.recommended:
            args += ["--params-file", str(RECOMMENDED_PARAMS)]
        args += ["-p", f"estimator.adapt_stiffness:={'true' if self.adapt else 'false'}"]
        return args

    @property
    def goal_mode(self) -> int:
        return GOAL_REGULATE if self.mode == "regulation" else GOAL_PIVOT


EXPERIMENTS: Dict[str, Experiment] = {e.key: e for e in [
    Experiment("regulation", "regulation", "regulation", False, False,
               "x_c ~2 mm, theta_c ~0.04 rad"),
    Experiment("regulation_adapt", "regulation + Ks adaptation", "regulation", True, False,
               "x_c ~2 mm, theta_c ~0.04 rad"),
    Experiment("regulation_adapt_recommended", "regulation + Ks adaptation, recommended estimator",
               "regulation", True, True, "(paper's estimator: ~2 mm, ~0.04 rad)"),
    Experiment("pivoting", "pivoting", "pivoting", False, False, "theta_c 0.09 rad"),
    Experiment("pivoting_adapt", "pivoting + Ks adaptation", "pivoting", True, False, "theta_c 0.02 rad"),
    Experiment("pivoting_adapt_recommended", "pivoting + Ks adaptation, recommended estimator",
               "pivoting", True, True, "(paper's estimator: 0.02 rad)"),
]}


def draw_targets(seed: int) -> Dict[str, float]:
    """The run's targets, uniform in the Table I ranges, from its seed (the
    same seed gives the same targets in every experiment: paired runs)."""
    rng = np.random.default_rng(seed)
    return {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in TARGET_RANGES.items()}


# ---------------------------------------------------------------------------
# Processes

def _pdeathsig():
    """In the child: default SIGINT/SIGTERM (a runner started in the
    background by a shell ignores SIGINT, and that would be inherited), and
    SIGTERM when the parent dies (Linux)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:
        pass


class Processes:
    """Children of the runner (node, mock), each in its own process group,
    its output to a log file.  ``stop`` sends SIGINT (clean DDS exit), then
    SIGTERM, then SIGKILL, to that child's group only."""

    def __init__(self, env: Dict[str, str]):
        self.env = env
        self.children: List[Tuple[str, subprocess.Popen, object]] = []

    def start(self, name: str, argv: Sequence[str], log_path: Path) -> subprocess.Popen:
        log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(log_path, "w")
        log.write("$ " + " ".join(str(a) for a in argv) + "\n")
        log.flush()
        p = subprocess.Popen([str(a) for a in argv], stdout=log, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, env=self.env, cwd=str(REPO),
                             start_new_session=True, preexec_fn=_pdeathsig)
        self.children.append((name, p, log))
        return p

    def stop(self, p: subprocess.Popen, timeout: float = 5.0) -> Optional[int]:
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if p.poll() is not None:
                break
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                break
            try:
                p.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        for i, (name, q, log) in enumerate(self.children):
            if q is p:
                log.close()
                del self.children[i]
                break
        return p.returncode

    def stop_all(self) -> None:
        for _name, p, _log in list(reversed(self.children)):
            self.stop(p, timeout=3.0)


def ros_env(domain: Optional[int] = None) -> Dict[str, str]:
    """The environment of the runner and its children: a private
    ROS_DOMAIN_ID (the given one, else $ROS_DOMAIN_ID, else random) and
    discovery on this machine only."""
    env = dict(os.environ)
    if domain is None:
        domain = int(env["ROS_DOMAIN_ID"]) if env.get("ROS_DOMAIN_ID") else \
            int.from_bytes(os.urandom(2), "little") % 100 + 100
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RUST_LOG", "info")
    return env


def mock_argv(seed: int, profile: str, start=START_PLANAR, duration: Optional[float] = None,
              extra: Sequence[str] = ()) -> List[str]:
    argv = [sys.executable if Path(sys.executable).exists() else VENV_PY, str(MOCK),
            "--profile", profile, "--seed", str(seed),
            "--initial-planar", ",".join(f"{v:g}" for v in start),
            "--set", "node.ground_truth_every=10"]
    if duration is not None:
        argv += ["--duration", f"{duration:g}"]
    return argv + list(extra)


def node_argv(binary: Path, exp: Experiment, extra_params: Sequence[str] = ()) -> List[str]:
    argv = [str(binary), "--ros-args", *exp.param_args(),
            "-r", "~/wrench:=/pr2/l_wrist_ft", "-r", "~/ee_pose:=/pr2/l_gripper_tool_pose",
            "-r", "~/surface_pose:=/pr2/table_tag_pose", "-r", "~/cmd_twist:=/pr2/l_arm_twist"]
    for p in extra_params:
        argv += ["-p", p]
    return argv


MOCK_STATS = re.compile(r"mock_pr2: ([\d.]+) s, loop ([\d.]+) Hz .*?max ([\d.]+) ms, stalls (\d+)")


def mock_stats(log_path: Path) -> Optional[Dict[str, float]]:
    try:
        text = log_path.read_text(errors="replace")
    except OSError:
        return None
    m = MOCK_STATS.search(text)
    if not m:
        return None
    return {"elapsed": float(m.group(1)), "loop_rate": float(m.group(2)), "period_max_ms": float(m.group(3)),
            "stalls": int(m.group(4))}


# ---------------------------------------------------------------------------
# The rclpy client

def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def state_row(m) -> tuple:
    c = m.covariance
    return (_stamp(m), m.mode, m.x_c, m.theta_c, m.f_c, m.k_s, c[0], c[5], c[10], c[15],
            m.x_e, m.y_e, m.theta_e, m.f_e, m.tau_e, m.nis, m.x_d, m.theta_d, m.f_d,
            m.command[0], m.command[1], m.command[2],
            float(m.in_contact), float(m.saturated), float(m.force_guard), float(m.initialised), m.fault)


def gt_row(m) -> tuple:
    return (_stamp(m), float(m.in_contact), m.x_c, m.theta_c, m.f_c, m.k_s, m.x_e, m.y_e, m.theta_e,
            m.deflection)


class Client:
    """The experiment's rclpy side: records ~/state and the ground truth,
    calls ~/tare and ~/stop, sends Manipulate goals, probes the twist."""

    def __init__(self, domain: int, node_ns: str = PRIV):
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from std_srvs.srv import Trigger
        from compliant_pivot_msgs.action import Manipulate
        from compliant_pivot_msgs.msg import ContactState, GroundTruth

        self.rclpy = rclpy
        self.Manipulate = Manipulate
        self.Trigger = Trigger
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("experiment_runner", context=self.ctx)
        reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.lock = threading.Lock()
        self.recording = False
        self.states: List[tuple] = []
        self.gts: List[tuple] = []
        self.last_state = None          # (wall time, row)
        self.last_gt = None
        n = self.node
        n.create_subscription(ContactState, f"{node_ns}/state", self._on_state, reliable)
        n.create_subscription(GroundTruth, "/pr2/ground_truth", self._on_gt, reliable)
        self.tare_cli = n.create_client(Trigger, f"{node_ns}/tare")
        self.stop_cli = n.create_client(Trigger, f"{node_ns}/stop")
        self.action = ActionClient(n, Manipulate, f"{node_ns}/manipulate")
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="runner_spin", daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._done.is_set() and self.ctx.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if self._done.is_set():
                    return
                raise

    def _on_state(self, msg):
        row = state_row(msg)
        with self.lock:
            self.last_state = (time.time(), row)
            if self.recording:
                self.states.append(row)

    def _on_gt(self, msg):
        row = gt_row(msg)
        with self.lock:
            self.last_gt = (time.time(), row)
            if self.recording:
                self.gts.append(row)

    # -- recording ---------------------------------------------------------------------
    def start_recording(self):
        with self.lock:
            self.states, self.gts = [], []
            self.recording = True

    def stop_recording(self) -> Tuple[List[tuple], List[tuple]]:
        with self.lock:
            self.recording = False
            return self.states, self.gts

    # -- waits ---------------------------------------------------------------------------
    @staticmethod
    def _wait(pred, timeout: float, step: float = 0.02):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            r = pred()
            if r:
                return r
            time.sleep(step)
        return pred()

    def wait_node(self, timeout: float) -> bool:
        """The node's action server and tare service are up."""
        end = time.monotonic() + timeout
        ok = self.action.wait_for_server(timeout_sec=timeout)
        return ok and self.tare_cli.wait_for_service(timeout_sec=max(0.1, end - time.monotonic()))

    def wait_inputs(self, since_wall: float, x_e0: float, timeout: float) -> Optional[str]:
        """Wait until the node's state shows the mock's inputs: a state
        stamped after ``since_wall`` (the mock's stamps are this machine's
        clock), no fault, x_e at the start pose, and ground truth arriving.
        Returns None when ready, else what was missing."""
        def ready():
            with self.lock:
                s, g = self.last_state, self.last_gt
            now = time.time()
            if s is None or s[1][0] < since_wall or now - s[0] > 0.5:
                return False
            row = s[1]
            if row[-1] or abs(row[10] - x_e0) > 0.005:
                return False
            return g is not None and g[1][0] >= since_wall and now - g[0] < 0.5
        if self._wait(ready, timeout):
            return None
        with self.lock:
            s, g = self.last_state, self.last_gt
        return (f"node inputs not ready after {timeout:.0f} s (last state: "
                f"{'none' if s is None else f'stamp {s[1][0]:.3f}, x_e {s[1][10]:.4f}, fault {s[1][-1]!r}'}; "
                f"ground truth: {'none' if g is None else f'stamp {g[1][0]:.3f}'}; since {since_wall:.3f})")

    def _call(self, cli, timeout: float):
        if not cli.wait_for_service(timeout_sec=timeout):
            return None
        fut = cli.call_async(self.Trigger.Request())
        if not self._wait(lambda: fut.done(), timeout):
            return None
        return fut.result()

    def tare(self, timeout: float = 5.0):
        return self._call(self.tare_cli, timeout)

    def stop_node_goal(self, timeout: float = 3.0):
        return self._call(self.stop_cli, timeout)

    def current_mode(self) -> Optional[int]:
        with self.lock:
            return None if self.last_state is None else int(self.last_state[1][1])

    # -- goal --------------------------------------------------------------------------
    def run_goal(self, mode: int, targets: Dict[str, float], duration: float, timeout: float) -> Dict:
        """Send the goal (approach first) and wait for the result."""
        g = self.Manipulate.Goal()
        g.mode = mode
        g.approach = True
        g.x_d, g.theta_d, g.f_d = targets["x_d"], targets["theta_d"], targets["f_d"]
        g.duration = float(duration)
        out: Dict = {"t_send": time.time()}
        fut = self.action.send_goal_async(g)
        if not self._wait(lambda: fut.done(), 10.0):
            out["error"] = "no answer to the goal request in 10 s"
            return out
        handle = fut.result()
        out["t_answer"] = time.time()
        out["accepted"] = bool(handle.accepted)
        if not handle.accepted:
            return out
        rfut = handle.get_result_async()
        if not self._wait(lambda: rfut.done(), timeout, step=0.05):
            out["error"] = f"no result in {timeout:.0f} s: goal cancelled"
            cfut = handle.cancel_goal_async()
            self._wait(lambda: cfut.done(), 3.0)
            self.stop_node_goal()
            return out
        res = rfut.result()
        out["t_result"] = time.time()
        out["status"] = int(res.status)
        out["success"] = bool(res.result.success)
        out["message"] = str(res.result.message)
        fs = res.result.final_state
        out["final_stamp"] = _stamp(fs)
        out["final_state"] = {k: float(getattr(fs, k)) for k in ("x_c", "theta_c", "f_c", "k_s")}
        out["final_state"]["mode"] = int(fs.mode)
        out["final_state"]["fault"] = str(fs.fault)
        return out

    # -- twist probe -------------------------------------------------------------------
    def probe_twist(self, window: float = 0.5, timeout: float = 3.0) -> Dict:
        """Listen to /pr2/l_arm_twist (best effort: the node writes reliably,
        a best-effort reader matches) for ``window`` seconds after the first
        message (at most ``timeout``), in a separate short-lived node so the
        runner does not take 1 kHz messages during the goal."""
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from geometry_msgs.msg import TwistStamped
        rec: List[Tuple[float, float, str]] = []   # (stamp, max |component|, frame)
        node = self.rclpy.create_node("experiment_twist_probe", context=self.ctx)

        def cb(m):
            t = m.twist
            mx = max(abs(t.linear.x), abs(t.linear.y), abs(t.linear.z),
                     abs(t.angular.x), abs(t.angular.y), abs(t.angular.z))
            rec.append((_stamp(m), mx, m.header.frame_id))
        node.create_subscription(TwistStamped, "/pr2/l_arm_twist", cb,
                                 QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                            reliability=ReliabilityPolicy.BEST_EFFORT))
        ex = SingleThreadedExecutor(context=self.ctx)
        ex.add_node(node)
        t0 = time.monotonic()
        first = None
        try:
            while True:
                now = time.monotonic()
                if first is None and rec:
                    first = now
                if first is not None and now - first >= window:
                    break
                if first is None and now - t0 >= timeout:
                    break
                ex.spin_once(timeout_sec=0.02)
        finally:
            ex.shutdown(timeout_sec=0.5)
            node.destroy_node()
        return {"n": len(rec), "max_abs": max((r[1] for r in rec), default=None),
                "zero": bool(rec) and all(r[1] == 0.0 for r in rec)}

    def close(self):
        self._done.set()
        self._thread.join(timeout=2.0)
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            if self.ctx.ok():
                self.rclpy.shutdown(context=self.ctx)


# ---------------------------------------------------------------------------
# One run

@dataclass
class RunConfig:
    duration: float = 15.0
    profile: str = "paper"
    start: Tuple[float, float, float] = START_PLANAR
    input_timeout: float = 20.0
    settle: float = 0.5          # s after the inputs are seen, before the tare
    tare_wait: float = 0.6       # s after the tare's answer (200 samples at 1 kHz, + margin)
    goal_margin: float = 45.0    # s on top of the duration (approach, slack)
    mock_extra: Tuple[str, ...] = ()


def run_once(client: Client, procs: Processes, exp: Experiment, k: int, seed: int,
             out_dir: Path, cfg: RunConfig, node_cmd: Optional[Sequence[str]] = None) -> Dict:
    """One run of an experiment; returns its record (also written as
    run_<k>.json beside the CSV by the caller).  With ``node_cmd`` the node
    is started for this run (fresh estimator: the EKF keeps its learnt Ks
    across goals, so a node kept over runs starts each run from the previous
    run's Ks) and stopped after it; else it is already running."""
    targets = draw_targets(seed)
    rec: Dict = {"experiment": exp.key, "run": k, "seed": seed, "targets": targets,
                 "duration": cfg.duration, "profile": cfg.profile, "start": list(cfg.start), "ok": False}
    t_wall0 = time.time()
    node = None
    if node_cmd is not None:
        node = procs.start("node", node_cmd, out_dir / f"node_run_{k}.log")
    mock_log = out_dir / f"mock_run_{k}.log"
    mock = procs.start("mock", mock_argv(seed, cfg.profile, cfg.start,
                                         duration=cfg.duration + cfg.goal_margin + 60.0,
                                         extra=cfg.mock_extra), mock_log)
    try:
        if node is not None and not client.wait_node(30.0):
            rec["failure"] = (f"node did not come up in 30 s (exit status {node.poll()}): "
                              f"see {out_dir / f'node_run_{k}.log'}")
            return rec
        err = client.wait_inputs(t_wall0, cfg.start[0], cfg.input_timeout)
        if err:
            rec["failure"] = err if mock.poll() is None else f"mock exited ({mock.returncode}): see {mock_log}"
            return rec
        time.sleep(cfg.settle)
        r = client.tare()
        if r is None or not r.success:
            rec["failure"] = "tare failed: " + ("no answer" if r is None else r.message)
            return rec
        rec["tare_message"] = r.message
        # The tare averages the next sensor.tare_samples (200) wrench samples
        # after answering; the node rejects goals until it is done.
        time.sleep(cfg.tare_wait)
        client.start_recording()
        res = client.run_goal(exp.goal_mode, targets, cfg.duration, cfg.duration + cfg.goal_margin)
        states, gts = client.stop_recording()
        rec["goal"] = res
        twist = client.probe_twist()
        rec["twist_after"] = twist
        if states:
            cols = analysis.join(states, gts)
            analysis.write_csv(out_dir / f"run_{k}.csv", cols)
            t_end = None
            if "final_stamp" in res and analysis.manip_start(cols) is not None:
                t_end = res["final_stamp"] - analysis.manip_start(cols)
            rec["t_end"] = t_end
            m = analysis.run_metrics(cols, exp.mode, t_end)
            if analysis.manip_start(cols) is not None:
                rec["approach_time"] = analysis.manip_start(cols) - res["t_send"]
        else:
            m = {"manipulated": False, "samples": 0}
        rec["metrics"] = m
        rec["samples"] = {"state": len(states), "ground_truth": len(gts)}
        rec["failure"] = _failure(res, m, twist)
        rec["ok"] = rec["failure"] is None
        return rec
    finally:
        procs.stop(mock)
        if node is not None:
            rec["node_exit"] = procs.stop(node)
        rec["wall_time"] = time.time() - t_wall0
        rec["mock"] = mock_stats(mock_log)


def _failure(res: Dict, m: Dict, twist: Dict) -> Optional[str]:
    if "error" in res:
        return res["error"]
    if not res.get("accepted"):
        return "goal rejected"
    if not res.get("success"):
        return f"goal failed (status {res.get('status')}): {res.get('message')}"
    if not m.get("manipulated"):
        return "no regulation / pivoting phase in ~/state"
    if not m.get("contact_kept"):
        return f"contact lost ({m.get('contact_lost_samples')} ground-truth samples out of contact)"
    if twist["n"] == 0:
        return "no twist received after the goal"
    if not twist["zero"]:
        return f"non-zero twist after the goal (max component {twist['max_abs']:.3g})"
    return None
