"""One run of the paper's protocol without DDS: the node's own core against
the mock PR2's physics in Rust, in one process
(target/release/compliant_pivot_headless, src/headless/), stepped in
simulated time exactly as the lock-step run over DDS steps it
(protocol._run_lockstep: tare at SIM_START + SIM_SETTLE, the goal
SIM_TARE later, or, while the node's default tare runs on, later by
TARE_WAIT steps; with ``fixed_tare`` the runs over DDS' fixed 2 s tare),
the states and ground truth from the goal to its result,
then the twist watched). Its record has the same fields and metrics as the
DDS run's; runs are independent, so ``run_many`` runs them in parallel.

The mock's configuration is resolved here as mock_pr2_node.py resolves it (its
config file, the profile, the ``--set`` overrides, the start pose, the
seed), and handed to the Rust physics field for field.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import yaml

from cp_ros import process

from . import protocol
from .analysis import GtRow, StateRow
from .protocol import Experiment, RunConfig

HEADLESS_BIN = process.REPO / "target" / "release" / "compliant_pivot_headless"


def mock_config(seed: int, cfg: RunConfig) -> Dict:
    """The ``physics`` and ``node`` sections mock_pr2_node.py would run with
    (protocol.mock_argv's arguments, lock-step)."""
    from mock_pr2.config import load_config, physics_params

    sets = [cfg.mock_extra[i + 1] for i in range(0, len(cfg.mock_extra) - 1, 2) if cfg.mock_extra[i] == "--set"]
    overrides = list(sets) + [
        f"physics.initial_planar=[{', '.join(repr(float(v)) for v in cfg.start)}]",
        f"physics.seed={seed}",
        "node.ground_truth_every=10",
        f"node.sim_start={protocol.SIM_START!r}",
    ]
    c = load_config(None, cfg.profile, overrides)
    return {"physics": dataclasses.asdict(physics_params(c)), "node": dict(c.get("node") or {})}


def run_spec(exp: Experiment, seed: int, cfg: RunConfig) -> Dict:
    t = protocol.draw_targets(seed, cfg.force_scale)
    return {
        "mock": mock_config(seed, cfg),
        "goal": {"mode": exp.goal_mode, "approach": True, "x_d": t["x_d"], "theta_d": t["theta_d"],
                 "f_d": t["f_d"], "duration": float(cfg.duration)},
        "settle": protocol.SIM_SETTLE,
        "tare": protocol.SIM_TARE,
        "tare_wait": 0.0 if cfg.fixed_tare else protocol.TARE_WAIT,
        "margin": cfg.goal_margin,
    }


def node_ros_args(exp: Experiment, extra_params: Sequence[str], fixed_tare: bool = False) -> List[str]:
    """The node's --ros-args in a headless run (protocol.node_argv's
    parameters; with ``fixed_tare``, the runs over DDS' fixed tare)."""
    args = ["--ros-args", *exp.param_args()]
    for p in [*protocol.SIM_PARAMS, *(protocol.FIXED_TARE if fixed_tare else ()), *extra_params]:
        args += ["-p", p]
    return args


def run_once(exp: Experiment, k: int, seed: int, out_dir: Path, cfg: RunConfig,
             extra_params: Sequence[str] = (), binary: Path = HEADLESS_BIN) -> Dict:
    """One run; its record as protocol.run_once gives it (``mock`` holds the
    sim time and the wall time of the run)."""
    targets = protocol.draw_targets(seed, cfg.force_scale)
    rec: Dict = {"experiment": exp.key, "run": k, "seed": seed, "targets": targets,
                 "duration": cfg.duration, "profile": cfg.profile, "start": list(cfg.start), "ok": False,
                 "headless": True}
    t0 = time.time()
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", dir=out_dir, delete=False) as f:
        yaml.safe_dump(run_spec(exp, seed, cfg), f)
        spec_path = Path(f.name)
    try:
        r = subprocess.run([str(binary), str(spec_path), *node_ros_args(exp, extra_params, cfg.fixed_tare)],
                           capture_output=True, text=True)
    finally:
        spec_path.unlink(missing_ok=True)
    (out_dir / f"node_run_{k}.log").write_text(r.stderr)
    if r.returncode != 0:
        rec["failure"] = f"headless run exited {r.returncode}: {r.stderr.strip().splitlines()[-1:]}"
        rec["wall_time"] = time.time() - t0
        return rec
    out = json.loads(r.stdout)
    rec["wall_time"] = time.time() - t0
    rec["mock"] = {"headless": True, "sim_time": out["sim_time"], "elapsed": rec["wall_time"]}
    tare = out.get("tare")
    if not tare or not tare["success"]:
        rec["failure"] = "tare failed: " + ("no answer" if not tare else tare["message"])
        return rec
    rec["tare_message"] = tare["message"]
    res = out["goal"]
    t_goal = out["t_goal"]
    t_last = res.get("final_stamp", float("inf"))
    # src/headless writes each sample as an array in the records' field order.
    states = [r for r in map(StateRow._make, out["states"]) if t_goal < r.stamp <= t_last]
    gts = [g for g in map(GtRow._make, out["gts"]) if t_goal < g.stamp <= t_last]
    rec["goal"] = res
    rec["twist_after"] = out["twist_after"]
    protocol._record_metrics(rec, exp, res, states, gts, out_dir, k, t_goal)
    rec["state_gaps"] = protocol._gaps(states, 0.01)
    rec["failure"] = protocol._failure(res, rec["metrics"], rec["twist_after"])
    if rec["failure"] is None and rec["state_gaps"]:
        rec["failure"] = f"{rec['state_gaps']} gap(s) in the recorded ~/state"
    rec["ok"] = rec["failure"] is None
    return rec


def run_many(tasks: Sequence[tuple], jobs: int, on_done: Optional[Callable[[Dict], None]] = None,
             **kw) -> List[Dict]:
    """``run_once(*task, **kw)`` for every task on ``jobs`` workers; the
    records in the tasks' order (the same whatever ``jobs``)."""
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = [pool.submit(run_once, *t, **kw) for t in tasks]
        out = []
        for fut in futures:
            rec = fut.result()
            if on_done is not None:
                on_done(rec)
            out.append(rec)
    return out
