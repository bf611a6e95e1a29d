"""The paper's protocol (docs/design.md section 10) against the real node and the
mock PR2, through DDS.

One run: a fresh mock PR2 process (fixed seed) at the start pose, bar in
free air; wait until the node's ``~/state`` shows the mock's inputs; call
``~/tare``; send a Manipulate goal (approach first, targets drawn from the
run's seed, ``duration`` seconds); record ``~/state`` and
``/pr2/ground_truth`` until the result; then listen to ``/pr2/l_arm_twist``
for a moment to check that the command is zero; stop the mock.

The node and the mock run once per run by default (run_experiments.py
--node-per experiment keeps one node over an experiment's runs; its estimator
still restarts from estimator.ks_initial at each new contact, i.e. each run,
unless estimator.keep_ks is true).  Children (cp_ros.process.Child) run in
their own process groups, are sent SIGTERM if this process dies
(PR_SET_PDEATHSIG), and are stopped by ``Processes`` on exit.  The runner
keeps light: it subscribes only to the 100 Hz state and a 100 Hz ground
truth (the mock publishes every 10th sample), and to the 1 kHz twist only in
the short window after each goal.
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from cp_ros import process

from . import analysis
from .analysis import GtRow, StateRow
from .client import GATE_TOPIC, PAUSED_TOPIC, Client

REPO = process.REPO
VENV_PY = REPO / ".venv" / "bin" / "python"
MOCK = REPO / "scripts" / "mock_pr2_node.py"
NODE_BIN = process.RELEASE_BIN
DEFAULT_PARAMS = REPO / "config" / "default.yaml"
PAPER_PARAMS = REPO / "config" / "paper.yaml"


# Start pose (planar, surface frame): grasp point (x_e, y_e) and hand angle.
# The mock's default is (0.25, 0.10, 0.75): the bar hangs at 0.73 rad with
# its tip 2 cm above the table, and the approach to 1 N ends near
# theta_c = 0.30, i.e. with the contact at x_e - L cos(0.30) = x_e - 0.115.
# x_e = 0.315 puts that contact at x = 0.20, the centre of the target range
# 0.2 +- 0.05 m (the table tag is the surface origin).
START_PLANAR = (0.315, 0.10, 0.75)


class PlanarPose(NamedTuple):
    """A start pose (planar, surface frame): the grasp point and the hand
    angle, as mock_pr2_node.py --initial-planar takes them."""
    x_e: float
    y_e: float
    theta_e: float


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

# Lock-step (the default of run_experiments.py): the node on simulated time
# (-p use_sim_time:=true) with its DEFAULT timeouts, the mock in lock-step
# (mock_pr2_node.py --lockstep --gate) from sim time SIM_START; the runner holds
# the mock at fixed sim times (the gate) to tare and to send the goal, so
# every run sees the same samples at the same sim times on any machine.
SIM_START = 100.0
SIM_SETTLE = 1.0        # s of sim time from the start to the tare (inputs seen, settled)
# The tare measures the bias and the noise over sensor.tare_time of stamps and
# answers then. The node's default tare lengthens with the sensor (10 s, more
# for a slow or low-passed one: docs/design.md §4, "The tare's length"). The
# runs over DDS hold the goal at a fixed sim time, so they tare for a fixed
# 2 s (FIXED_TARE; at the mock's 1 kHz, 2000 samples: its colour measured,
# its bias to 3 mN); the headless runs tare as the node does by default,
# their goal SIM_TARE after the tare or, while it runs on, later by TARE_WAIT
# steps (run_experiments.py --fixed-tare: as over DDS).
SIM_TARE_TIME = 2.0
SIM_TARE = SIM_TARE_TIME + 0.6  # s of sim time from the tare to the goal (the tare, + margin)
TARE_WAIT = 1.0         # s of sim time by which a headless goal waits on while the tare runs
TARE_TIMEOUT = 120.0    # s a real-time run waits for the tare (sensor.tare_time_max 90 s, + margin)
SIM_PARAMS = ("use_sim_time:=true",)
FIXED_TARE = (f"sensor.tare_time:={SIM_TARE_TIME!r}", "sensor.tare_samples:=0.0")
# Lock-step flow control during the goal: the mock may run at most this far
# (sim time) ahead of the last ~/state and ground truth the runner has
# received.  The node's ~/state writer keeps 10 unacknowledged samples (100 Hz)
# and drops beyond them rather than stall the control loop; a runner stalled
# by a loaded machine would then record a gap.  Held to 5 samples, nothing is
# lost, and the held mock changes nothing in sim time.
FLOW_WINDOW = 0.05
# Lock-step: the mock's wall-clock bound on a step's twist.  The mock's own
# default (1 s) was hit twice in 120 runs on a loaded two-core machine.
STEP_TIMEOUT = 10.0
# Lock-step: wall-clock bound on the goal's answer and on the first twist
# after the result (hang detection only).
LOCKSTEP_WALL_BOUND = 60.0


@dataclass(frozen=True)
class Experiment:
    key: str
    label: str
    mode: str            # "regulation" | "pivoting"
    adapt: bool
    papers_estimator: bool  # config/paper.yaml after default.yaml; else the defaults
    paper: str           # the paper's figure (docs/design.md section 7)

    def param_args(self) -> List[str]:
        args = ["--params-file", str(DEFAULT_PARAMS)]
        if self.papers_estimator:
            args += ["--params-file", str(PAPER_PARAMS)]
        args += ["-p", f"estimator.adapt_stiffness:={'true' if self.adapt else 'false'}"]
        return args

    @property
    def goal_mode(self) -> int:
        return GOAL_REGULATE if self.mode == "regulation" else GOAL_PIVOT


EXPERIMENTS: Dict[str, Experiment] = {e.key: e for e in [
    Experiment("regulation", "regulation, paper's estimator", "regulation", False, True,
               "x_c ~2 mm, theta_c ~0.04 rad"),
    Experiment("regulation_adapt", "regulation + Ks adaptation, paper's estimator", "regulation", True, True,
               "x_c ~2 mm, theta_c ~0.04 rad"),
    Experiment("regulation_default", "regulation, default estimator",
               "regulation", True, False, "(paper's estimator: ~2 mm, ~0.04 rad)"),
    Experiment("pivoting", "pivoting, paper's estimator", "pivoting", False, True, "theta_c 0.09 rad"),
    Experiment("pivoting_adapt", "pivoting + Ks adaptation, paper's estimator", "pivoting", True, True,
               "theta_c 0.02 rad"),
    Experiment("pivoting_default", "pivoting, default estimator",
               "pivoting", True, False, "(paper's estimator: 0.02 rad)"),
]}


def draw_targets(seed: int, force_scale: float = 1.0) -> Dict[str, float]:
    """The run's targets, uniform in the Table I ranges, from its seed (the
    same seed gives the same targets in every experiment: paired runs).
    ``force_scale`` scales the force target (a soft grasp holds Table I's
    forces only with deflections beyond the envelope's angle)."""
    rng = np.random.default_rng(seed)
    t = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in TARGET_RANGES.items()}
    t["f_d"] *= force_scale
    return t


# ---------------------------------------------------------------------------
# Processes

class Processes:
    """Children of the runner (node, mock), each in its own process group,
    its output to a log file, sent SIGTERM if the runner dies.  ``stop``
    sends SIGINT (clean DDS exit), then SIGTERM, then SIGKILL, to that
    child's group only."""

    def __init__(self, env: Dict[str, str]):
        self.env = env
        self.children: List[process.Child] = []

    def start(self, argv: Sequence, log_path: Path) -> process.Child:
        child = process.Child(argv, env=self.env, log=log_path, own_group=True, die_with_parent=True)
        self.children.append(child)
        return child

    def stop(self, child: process.Child, timeout: float = 5.0) -> Optional[int]:
        rc = child.stop(timeout)
        if child in self.children:
            self.children.remove(child)
        return rc

    def stop_all(self) -> None:
        for child in list(reversed(self.children)):
            self.stop(child, timeout=3.0)


def mock_argv(seed: int, profile: str, start=START_PLANAR, duration: Optional[float] = None,
              extra: Sequence[str] = (), lockstep: bool = False) -> List[str]:
    argv = [sys.executable if Path(sys.executable).exists() else VENV_PY, str(MOCK),
            "--profile", profile, "--seed", str(seed),
            "--initial-planar", ",".join(f"{v:g}" for v in start),
            "--set", "node.ground_truth_every=10"]
    if lockstep:
        argv += ["--lockstep", "--step-timeout", str(STEP_TIMEOUT), "--gate", "--set", f"node.sim_start={SIM_START:g}",
                 "--set", f"node.gate_topic={GATE_TOPIC}", "--set", f"node.paused_topic={PAUSED_TOPIC}"]
    if duration is not None:
        argv += ["--duration", f"{duration:g}"]
    return argv + list(extra)


def node_argv(binary: Path, exp: Experiment, extra_params: Sequence[str] = ()) -> List[str]:
    return process.node_argv(binary, [
        *exp.param_args(),
        "-r", "~/wrench:=/pr2/l_wrist_ft", "-r", "~/ee_pose:=/pr2/l_gripper_tool_pose",
        "-r", "~/surface_pose:=/pr2/table_tag_pose", "-r", "~/cmd_twist:=/pr2/l_arm_twist"], extra_params)


MOCK_STATS = re.compile(r"mock_pr2: ([\d.]+) s, loop ([\d.]+) Hz .*?max ([\d.]+) ms, stalls (\d+)")
MOCK_LOCKSTEP_STATS = re.compile(r"mock_pr2: lock-step, ([\d.]+) s of sim time in ([\d.]+) s of wall time "
                                 r"\(([\d.]+)x real time.*?step timeouts (\d+), late twists (\d+)")


def mock_stats(log_path: Path) -> Optional[Dict[str, float]]:
    try:
        text = log_path.read_text(errors="replace")
    except OSError:
        return None
    m = MOCK_LOCKSTEP_STATS.search(text)
    if m:
        return {"lockstep": True, "sim_time": float(m.group(1)), "elapsed": float(m.group(2)),
                "realtime_factor": float(m.group(3)), "step_timeouts": int(m.group(4)),
                "late_twists": int(m.group(5))}
    m = MOCK_STATS.search(text)
    if not m:
        return None
    return {"elapsed": float(m.group(1)), "loop_rate": float(m.group(2)), "period_max_ms": float(m.group(3)),
            "stalls": int(m.group(4))}


# ---------------------------------------------------------------------------
# One run

@dataclass
class RunConfig:
    duration: float = 15.0
    profile: str = "paper"
    start: PlanarPose = PlanarPose(*START_PLANAR)   # a plain (x_e, y_e, theta_e) is taken as one
    input_timeout: float = 20.0
    settle: float = 0.5          # s after the inputs are seen, before the tare
    tare_wait: float = 0.6       # s after the tare's answer, before the goal (200 samples at 1 kHz, + margin)
    goal_margin: float = 45.0    # s on top of the duration (approach, slack)
    mock_extra: Tuple[str, ...] = ()
    force_scale: float = 1.0     # scales the force target drawn from Table I
    lockstep: bool = False       # simulated time (the node with use_sim_time, the mock in lock-step)
    fixed_tare: bool = False     # headless: FIXED_TARE, the goal at its fixed time (over DDS: always)
    wall_factor: float = 100.0   # lock-step: wall-clock bounds = this x the sim time they cover (+ 30 s); a hang detector, generous: a loaded 2-core machine was seen at 0.017x real time

    def __post_init__(self):
        self.start = PlanarPose(*self.start)


def run_once(client: Client, procs: Processes, exp: Experiment, k: int, seed: int,
             out_dir: Path, cfg: RunConfig, node_cmd: Optional[Sequence[str]] = None) -> Dict:
    """One run of an experiment; returns its record (also written as
    run_<k>.json beside the CSV by the caller).  With ``node_cmd`` the node
    is started for this run (a fresh node: nothing of an earlier run is
    left, the tare bias included) and stopped after it; else it is already
    running (its estimator still starts the run's contact from
    estimator.ks_initial, unless estimator.keep_ks is true)."""
    targets = draw_targets(seed, cfg.force_scale)
    rec: Dict = {"experiment": exp.key, "run": k, "seed": seed, "targets": targets,
                 "duration": cfg.duration, "profile": cfg.profile, "start": list(cfg.start), "ok": False}
    t_wall0 = time.time()
    node = None
    if node_cmd is not None:
        node = procs.start(node_cmd, out_dir / f"node_run_{k}.log")
    mock_log = out_dir / f"mock_run_{k}.log"
    if cfg.lockstep:
        # The gate before the mock starts (latched: the new mock reads it,
        # not the last run's).
        t_settle_ns = _sim_ns(SIM_START + SIM_SETTLE)
        client.run_until(t_settle_ns)
    mock = procs.start(mock_argv(seed, cfg.profile, cfg.start,
                                         duration=cfg.duration + cfg.goal_margin + 60.0,
                                         extra=cfg.mock_extra, lockstep=cfg.lockstep), mock_log)
    try:
        if cfg.lockstep:
            return _run_lockstep(client, exp, rec, targets, node, mock, mock_log, k, out_dir, cfg)
        if node is not None and not client.wait_node(30.0):
            rec["failure"] = (f"node did not come up in 30 s (exit status {node.poll()}): "
                              f"see {out_dir / f'node_run_{k}.log'}")
            return rec
        err = client.wait_inputs(t_wall0, cfg.start.x_e, cfg.input_timeout)
        if err:
            rec["failure"] = err if mock.poll() is None else f"mock exited ({mock.returncode}): see {mock_log}"
            return rec
        time.sleep(cfg.settle)
        r = client.tare(timeout=TARE_TIMEOUT)
        if r is None or not r.success:
            rec["failure"] = "tare failed: " + ("no answer" if r is None else r.message)
            return rec
        rec["tare_message"] = r.message
        # The tare answers once it has measured the bias and the noise
        # (sensor.tare_time of wrench stamps); the short wait keeps its end
        # out of the recording and of the approach time.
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


def _sim_ns(t: float) -> int:
    """Sim time ``t`` [s] in ns, on the mock's 1 ms step grid."""
    return int(round(t * 1000.0)) * 1_000_000


def _run_lockstep(client: Client, exp: Experiment, rec: Dict, targets: Dict[str, float], node, mock,
                  mock_log: Path, k: int, out_dir: Path, cfg: RunConfig) -> Dict:
    """``run_once`` in lock-step: the mock is held (gate) at sim time
    SIM_START + SIM_SETTLE for the inputs check and the tare, at + SIM_TARE
    for the goal; the goal is sent while the mock holds and the mock let go
    once it is answered.  The recording keeps the states and ground truth
    stamped after the goal was sent up to the result's stamp: the same rows
    in every run of a seed."""
    def bound(sim_s: float) -> float:
        return cfg.wall_factor * sim_s + 30.0

    def mock_gone() -> Optional[str]:
        return None if mock.poll() is None else f"mock exited ({mock.returncode}): see {mock_log}"

    if node is not None and not client.wait_node(30.0):
        rec["failure"] = (f"node did not come up in 30 s (exit status {node.poll()}): "
                          f"see {out_dir / f'node_run_{k}.log'}")
        return rec
    t_settle = SIM_START + SIM_SETTLE
    if not client.wait_paused(_sim_ns(t_settle), bound(SIM_SETTLE) + cfg.input_timeout):
        rec["failure"] = mock_gone() or f"the mock did not reach sim time {t_settle:.3f}: see {mock_log}"
        return rec
    err = client.wait_inputs_sim(t_settle, cfg.start.x_e, 10.0)
    if err:
        rec["failure"] = mock_gone() or err
        return rec
    future = client.tare_async()
    t_goal = t_settle + SIM_TARE
    client.run_until(_sim_ns(t_goal))
    if not client.wait_paused(_sim_ns(t_goal), bound(SIM_TARE)):
        rec["failure"] = mock_gone() or f"the mock did not reach sim time {t_goal:.3f}: see {mock_log}"
        return rec
    from cp_ros.peer import WaitTimeout, wait_for

    r = None
    if future is not None:
        try:
            wait_for(future.done, 10.0, "the tare's answer", step=0.005)
            r = future.result()
        except WaitTimeout:
            r = None
    if r is None or not r.success:
        rec["failure"] = "tare failed: " + ("no answer" if r is None else r.message)
        return rec
    rec["tare_message"] = r.message
    client.start_recording()
    # Wall-clock bounds here only detect a hang (sim time does not move
    # without the node): generous, as a machine at load 50 was seen to need
    # more than 10 s for a goal's answer and 3 s for the first twist after it.
    res = client.run_goal(exp.goal_mode, targets, cfg.duration, bound(cfg.duration + cfg.goal_margin),
                          on_answer=lambda: client.follow(FLOW_WINDOW, t_goal), request_timeout=LOCKSTEP_WALL_BOUND)
    res["t_send_sim"] = t_goal
    if "final_stamp" in res and not client.wait_stamps(res["final_stamp"], 30.0):
        res["recording"] = "states or ground truth up to the result's stamp did not arrive in 30 s"
    states, gts = client.stop_recording()
    client.unfollow(_sim_ns(SIM_START + 1e6))
    t_last = res.get("final_stamp", float("inf"))
    states = [r for r in states if t_goal < r.stamp <= t_last]
    gts = [g for g in gts if t_goal < g.stamp <= t_last]
    rec["goal"] = res
    rec["twist_after"] = client.probe_twist(timeout=LOCKSTEP_WALL_BOUND)
    _record_metrics(rec, exp, res, states, gts, out_dir, k, t_goal)
    rec["state_gaps"] = _gaps(states, 0.01)
    rec["failure"] = _failure(res, rec["metrics"], rec["twist_after"])
    if rec["failure"] is None and rec["state_gaps"]:
        rec["failure"] = f"{rec['state_gaps']} gap(s) in the recorded ~/state (a lost sample)"
    rec["ok"] = rec["failure"] is None
    return rec


def _gaps(rows: Sequence[StateRow], period: float) -> int:
    """Intervals between consecutive stamps longer than 1.5 periods."""
    st = [r.stamp for r in rows]
    return sum(1 for a, b in zip(st, st[1:]) if b - a > 1.5 * period)


def _record_metrics(rec: Dict, exp: Experiment, res: Dict, states: Sequence[StateRow],
                    gts: Sequence[GtRow], out_dir: Path, k: int,
                    t_send: float) -> None:
    if states:
        cols = analysis.join(states, gts)
        analysis.write_csv(out_dir / f"run_{k}.csv", cols)
        t_end = None
        if "final_stamp" in res and analysis.manip_start(cols) is not None:
            t_end = res["final_stamp"] - analysis.manip_start(cols)
        rec["t_end"] = t_end
        m = analysis.run_metrics(cols, exp.mode, t_end)
        if analysis.manip_start(cols) is not None:
            rec["approach_time"] = analysis.manip_start(cols) - t_send
    else:
        m = {"manipulated": False, "samples": 0}
    rec["metrics"] = m
    rec["samples"] = {"state": len(states), "ground_truth": len(gts)}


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
