#!/usr/bin/env python3
"""The robustness table: the default configuration on the mock PR2 with one
thing changed per row (the plant, or the sensor's mount told through the
parameters), regulation and pivoting, a few seeds each, against the same
targets as the experiment table.

    .venv/bin/python scripts/run_robustness.py [--runs 2] [--duration 15]
        [--rows nominal,bar_0.07,...] [--out results/robustness]
        [--seed 1000] [--jobs N] [--dds [--node-bin target/release/compliant_pivot] [--domain ID]]

Each row is one call of run_experiments.py (headless, or lock-step over DDS
with --dds; simulated time either way) with
the row's mock settings (``--mock-set``), node parameters (``--node-param``),
start pose and profile, into ``<out>/<row>/``; this script then reads each
row's summary.json and writes ``<out>/robustness.md``: per row and
experiment, runs ok, the mean (and worst) final estimate and task errors
of x_c and theta_c, and whether the row meets the targets (mean
final estimate and task error at most 2 mm and 0.01 rad, no run lost).
A row that cannot run is reported as such, never dropped.  Exit status 0
when every row met its targets, 1 otherwise, 2 for a bad argument.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import run_experiments
from experiments.protocol import EXPERIMENTS, NODE_BIN, REPO

EXPERIMENT_KEYS = ("regulation_default", "pivoting_default")

# Targets on the mean final errors of every row.
TARGET_X = 0.002          # m
TARGET_THETA = 0.01       # rad

# The mock's bar hangs at rest at theta_e - theta_0 = 0.73 rad; the start
# puts its tip 2 cm above the table and, after the approach to 1 N (theta_c
# near 0.30), the contact near x = 0.20, the centre of the targets' range.
THETA_0 = 0.02
START_ANGLE = 0.75
REST_ANGLE = START_ANGLE - THETA_0
APPROACH_ANGLE = 0.30
# A grasp softer than the paper's pushes at most k (theta_e - theta_0) / L as
# the bar flattens (0.08 N m/rad at 0.75 rad: 0.49 N, under what its
# approach needs): the hand starts steeper, the approach ending near 0.45 rad.
SOFT_START_ANGLE = 1.1
SOFT_APPROACH_ANGLE = 0.45


def start_for(bar_length: float = 0.12, theta_e: float = START_ANGLE,
              approach_angle: float = APPROACH_ANGLE) -> Tuple[float, float, float]:
    return (round(0.20 + bar_length * math.cos(approach_angle), 4),
            round(0.02 + bar_length * math.sin(theta_e - THETA_0), 4), theta_e)


@dataclass(frozen=True)
class Row:
    key: str
    label: str
    mock_set: Tuple[str, ...] = ()
    node_params: Tuple[str, ...] = ()
    start: Optional[Tuple[float, float, float]] = None
    profile: str = "paper"
    force_scale: float = 1.0


def _rows() -> List[Row]:
    rows = [Row("nominal", "nominal (the mock's paper profile)")]
    for L in (0.07, 0.09, 0.14):
        rows.append(Row(f"bar_{L:g}", f"bar length {L:g} m", (f"physics.bar_length={L:g}",), start=start_for(L)))
    for k in (0.08, 0.12, 0.3, 0.5):
        # A linear grasp softer than the paper's holds Table I's forces only
        # with deflections beyond the envelope's angle (0.08 N m/rad: 1.8 rad
        # at 1.25 N): the force target, the approach's threshold, the
        # estimator's contact forces and the pivoting force guard scale with
        # k / 0.17, as a user would set them for that grasp.
        s = min(1.0, k / 0.17)
        soft = () if s == 1.0 else (f"approach.force_threshold:={1.0 * s:.3f}",
                                    f"estimator.init_force:={0.5 * s:.3f}",
                                    f"estimator.contact_force_min:={0.2 * s:.3f}",
                                    f"controller.force_guard:=[{-3.0 * s:.3f},{-0.5 * s:.3f}]")
        start = start_for(theta_e=SOFT_START_ANGLE, approach_angle=SOFT_APPROACH_ANGLE) if k < 0.17 else None
        rows.append(Row(f"ks_{k:g}_linear", f"grasp {k:g} N m/rad, linear"
                        + (f" (forces x{s:.2f})" if soft else ""),
                        (f"physics.spring_k0={k:g}", "physics.spring_c3=0.0"), soft, start=start, force_scale=s))
        rows.append(Row(f"ks_{k:g}_stiffening", f"grasp {k:g} N m/rad, stiffening (c3 = 3)",
                        (f"physics.spring_k0={k:g}", "physics.spring_c3=3.0"), start=start))
    for off in (0.04, -0.04):
        # The mock's theta_0 is 0.02 by default: the untold offset is the whole of it.
        rows.append(Row(f"rest_offset_{off:+g}", f"grasp rest offset {off:+g} rad, not told",
                        (f"physics.theta_0={off:g}",)))
    for tilt in (0.1, 0.2):
        rows.append(Row(f"tilt_{tilt:g}", f"table tilted {tilt:g} rad (in the plane of motion)",
                        (f"physics.surface_rpy=[0.0,{tilt:g},0.0]",)))
    for yaw in (0.3, 1.0):
        rows.append(Row(f"tag_yaw_{yaw:g}", f"tag rotated {yaw:g} rad about its normal",
                        (f"physics.surface_rpy=[0.0,0.0,{yaw:g}]",)))
    for deg, rad in ((90, math.pi / 2), (180, math.pi)):
        rows.append(Row(f"sensor_roll_{deg}", f"sensor rolled {deg} deg about the tool axis, told",
                        (f"physics.sensor_rpy=[{rad:.9f},0.0,0.0]",),
                        (f"sensor.rotation_rpy:=[{rad:.9f},0.0,0.0]",)))
    # Twice the PR2's noise, not told: the tare measures it (docs/design.md §4, "Noise").
    rows.append(Row("noise_x2", "twice the PR2's noise, not told",
                    ("physics.noise_force=0.26", "physics.noise_torque=0.014")))
    # The mock's sensor noise profiles (params.py's noise_profiles()), not told.
    for name in ("grasp", "lowpass_10hz", "lowpass_100hz", "lowpass_500hz", "ar1_0.9", "quantised", "drift",
                 "pr2_recording"):
        rows.append(Row(f"noise_{name}", f"sensor noise profile {name}, not told",
                        (f"physics.noise_profile={name}",)))
    rows.append(Row("lag_50ms", "arm lag 50 ms", ("physics.lag_tau=0.05",)))
    rows.append(Row("bias_0.5N", "0.5 N force bias, removed by ~/tare",
                    ("physics.sensor_bias_force=[0.3,0.0,0.4]",)))
    rows.append(Row("friction_hard", "the mock's hard profile (friction 0.1 and the rest)", profile="hard"))
    return rows


ROWS: Dict[str, Row] = {r.key: r for r in _rows()}


def parse_args(argv: Sequence[str]):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="rows:\n" + "\n".join(f"  {k:24s} {r.label}" for k, r in ROWS.items()))
    ap.add_argument("--runs", type=int, default=2, help="seeds per row and experiment (default %(default)s)")
    ap.add_argument("--duration", type=float, default=15.0, help="seconds after the approach (default %(default)s)")
    ap.add_argument("--rows", default="all", help="comma-separated subset of the rows below (default: all)")
    ap.add_argument("--experiments", default=",".join(EXPERIMENT_KEYS),
                    help="experiments per row (default %(default)s)")
    ap.add_argument("--out", type=Path, default=REPO / "results" / "robustness")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--dds", action="store_true",
                    help="the real node over DDS (run_experiments.py --dds); default: headless")
    ap.add_argument("--jobs", type=int, default=None, help="headless: runs in parallel (default: the cores)")
    ap.add_argument("--node-bin", type=Path, default=NODE_BIN)
    ap.add_argument("--headless-bin", type=Path, default=None)
    ap.add_argument("--domain", type=int, default=None)
    args = ap.parse_args(argv)
    args.row_list = list(ROWS) if args.rows == "all" else [s.strip() for s in args.rows.split(",") if s.strip()]
    bad = [r for r in args.row_list if r not in ROWS]
    if bad:
        ap.error(f"unknown row(s) {', '.join(bad)}; known: {', '.join(ROWS)}")
    args.exp_list = [s.strip() for s in args.experiments.split(",") if s.strip()]
    bad = [e for e in args.exp_list if e not in EXPERIMENTS]
    if bad:
        ap.error(f"unknown experiment(s) {', '.join(bad)}")
    return args


def row_argv(args, row: Row) -> List[str]:
    argv = ["--runs", str(args.runs), "--duration", f"{args.duration:g}", "--experiments", ",".join(args.exp_list),
            "--out", str(args.out / row.key), "--seed", str(args.seed), "--profile", row.profile]
    if args.dds:
        argv += ["--dds", "--node-bin", str(args.node_bin)]
    else:
        if args.headless_bin is not None:
            argv += ["--headless-bin", str(args.headless_bin)]
        if args.jobs is not None:
            argv += ["--jobs", str(args.jobs)]
    if args.domain is not None:
        argv += ["--domain", str(args.domain)]
    if row.start is not None:
        argv += ["--start", ",".join(f"{v:g}" for v in row.start)]
    if row.force_scale != 1.0:
        argv += ["--force-scale", f"{row.force_scale:g}"]
    for s in row.mock_set:
        argv += ["--mock-set", s]
    for p in row.node_params:
        argv += ["--node-param", p]
    return argv


def _mean(s: Dict, key: str) -> Optional[float]:
    v = s.get(key) or {}
    return v.get("mean")


def _cell(s: Dict, key: str, scale: float, digits: int) -> str:
    v = s.get(key) or {}
    if v.get("mean") is None:
        return "—"
    return f"{v['mean'] * scale:.{digits}f} / {v['worst'] * scale:.{digits}f}"


def verdict(s: Dict) -> str:
    misses = []
    if s["ok"] < s["runs"]:
        misses.append(f"{s['runs'] - s['ok']} run(s) lost")
    for key, limit, unit, scale in (("final_est_x_c", TARGET_X, "mm", 1e3), ("final_task_x_c", TARGET_X, "mm", 1e3),
                                    ("final_est_theta_c", TARGET_THETA, "rad", 1.0),
                                    ("final_task_theta_c", TARGET_THETA, "rad", 1.0)):
        m = _mean(s, key)
        if m is None:
            continue
        if m > limit:
            misses.append(f"{key.replace('final_', '')} {m * scale:.3g} {unit}")
    return "yes" if not misses else "no: " + ", ".join(misses)


def table(results: List[Tuple[Row, str, Optional[Dict], str]]) -> str:
    lines = ["| row | experiment | runs ok | estimate x_c [mm] | estimate theta_c [rad] | task x_c [mm] "
             "| task theta_c [rad] | k_s final / true secant | targets met |", "|" + "---|" * 9]
    for row, key, s, err in results:
        label = EXPERIMENTS[key].label if key in EXPERIMENTS else key
        if s is None:
            lines.append(f"| {row.label} | {label} | — | — | — | — | — | — | not run: {err} |")
            continue
        ks = _mean(s, "final_k_s")
        gks = _mean(s, "final_gt_k_s")
        ks_cell = "—" if ks is None or gks is None else f"{ks:.3f} / {gks:.3f}"
        lines.append("| " + " | ".join([
            row.label, label, f"{s['ok']}/{s['runs']}", _cell(s, "final_est_x_c", 1e3, 2),
            _cell(s, "final_est_theta_c", 1.0, 4), _cell(s, "final_task_x_c", 1e3, 2),
            _cell(s, "final_task_theta_c", 1.0, 4), ks_cell, verdict(s)]) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str]) -> int:
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    started = datetime.datetime.now().astimezone()
    t0 = time.time()
    results: List[Tuple[Row, str, Optional[Dict], str]] = []
    interrupted = False
    for key in args.row_list:
        row = ROWS[key]
        print(f"\n=== robustness row {key}: {row.label}", flush=True)
        try:
            rc = run_experiments.main(row_argv(args, row))
        except KeyboardInterrupt:
            rc = 130
        # run_experiments.main takes SIGINT / SIGTERM itself and returns 130.
        interrupted = rc == 130
        summary_path = args.out / key / "summary.json"
        summaries = json.loads(summary_path.read_text())["summaries"] if summary_path.exists() else {}
        for exp in args.exp_list:
            s = summaries.get(exp)
            results.append((row, exp, s, "" if s else f"run_experiments exit status {rc}"))
        (args.out / "robustness.md").write_text(markdown(args, results, started, time.time() - t0) + "\n")
        if interrupted:
            break
    print("\n" + table(results), flush=True)
    met = all(s is not None and verdict(s) == "yes" for _, _, s, _ in results)
    if interrupted:
        return 130
    return 0 if met else 1


def markdown(args, results, started: datetime.datetime, wall: float) -> str:
    info = run_experiments.machine_info()
    met = sum(1 for _, _, s, _ in results if s is not None and verdict(s) == "yes")
    lines = [
        "# Robustness: the default configuration on the mock PR2, one change per row",
        "",
        f"Command: `{' '.join(['scripts/run_robustness.py'] + list(sys.argv[1:]))}`  ",
        f"Date: {started.isoformat(timespec='seconds')}; wall time {wall / 60:.1f} min  ",
        f"Machine: {info.get('uname')}; nproc {info.get('nproc')}; {info.get('cpu', '')}  ",
        f"Code: git {info.get('git', '?')}  ",
        f"Per row and experiment: {args.runs} run(s), seeds {args.seed}..{args.seed + args.runs - 1} "
        f"(targets drawn from Table I with the seed, as in the experiment table), {args.duration:g} s after the "
        "approach, " + ("lock-step over DDS (a fixed 2 s tare)" if args.dds else
                        "headless (the node's default tare)") + ", in simulated time; each row's full report (per-run rows, the node's and the "
        "mock's logs) under its directory.  ",
        f"Targets: mean final estimate and task error at most {TARGET_X * 1e3:g} mm on x_c and "
        f"{TARGET_THETA:g} rad on theta_c, no run lost. Cells: mean / worst over the successful runs. "
        f"Met: {met} of {len(results)}.",
        "",
        table(results),
        "",
        "Rows: " + "; ".join(f"`{r.key}`: " + (" ".join(r.mock_set + r.node_params) or "no change")
                             + (f", start {r.start}" if r.start else "")
                             + (f", force targets x{r.force_scale:.3g}" if r.force_scale != 1.0 else "") + (f", profile {r.profile}" if r.profile != "paper" else "")
                             for r in dict.fromkeys(r for r, _, _, _ in results)),
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
