#!/usr/bin/env python3
"""Run the paper's experiments (Almeida & Karayiannidis, IROS 2017, section
VI; docs/design.md section 10) against the compliant_pivot node and the mock PR2
through real DDS, and print the results table beside the paper's figures.

    .venv/bin/python scripts/run_experiments.py [--runs 20] [--duration 15]
        [--experiments regulation,pivoting_adapt,...] [--out results]
        [--profile paper] [--seed 1000] [--node-bin target/release/compliant_pivot]
        [--node-param key:=value ...] [--domain ID]

Each run starts the node (the experiment's estimator configuration: the
defaults, config/default.yaml, or the paper's, config/paper.yaml after it;
Ks adaptation on or off) and a fresh mock PR2 (seed = base seed + run index, printed) at
the start pose (grasp at (0.315, 0.10) in the surface frame, hand angle 0.75
rad, bar tip 2 cm above the table), waits until the node
sees the mock's inputs, tares in free air, sends a Manipulate goal (approach
along the normal until 1 N, then --duration s of regulation or pivoting
toward targets drawn uniformly from Table I with the run's seed: the same
targets and noise seed in every experiment, so runs are paired), records
~/state and /pr2/ground_truth until the result, checks that the twist after
it is zero and that contact was kept, and stops the mock.  Every run starts
its contact from Ks = estimator.ks_initial (0.17, as in the paper), also with
--node-per experiment (one node for all the runs of an experiment), unless
estimator.keep_ks is true (--node-param estimator.keep_ks:=true carries the
learnt Ks from run to run).

Output under --out (default results/): <experiment>/run_<k>.csv (time
series: state and ground truth side by side), run_<k>.json (seed, targets,
result, metrics), node_run_<k>.log, mock_run_<k>.log; summary.json; results.md (the
table, seeds, date, machine, durations, per-run rows).  A run that fails
(goal rejected or aborted, contact lost, non-zero twist after the goal,
inputs missing) is counted and listed, never dropped; the error statistics
are over the runs that succeeded.  Exit status 0 when every run succeeded,
1 when some failed, 2 for a bad argument or set-up, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

from cp_ros.env import DOMAIN_RANGE, ros_env
from experiments import analysis, headless, protocol
from experiments.protocol import EXPERIMENTS, REPO

DEFINITIONS = f"""\
Definitions. *Estimate error*: |x_hat - x_true| (node's ~/state against the mock's
ground truth at the same wrench stamp); *task error*: |x_true - x_d|. *Final*: the
signed error averaged over the last {analysis.FINAL_WINDOW:g} s of the goal, then its
absolute value. Cells are "mean / worst" over the successful runs. f_c task error is
not given for pivoting (the pivoting controller does not control the force).
*Converged*: the time from the end of the approach after which
|theta_true - theta_d| < {analysis.CONV_THETA:g} rad and |x_true - x_d| < {analysis.CONV_X * 1e3:g} mm hold
until the end of the goal; "k/n" runs converged, then mean / worst time over those.
*Failed run*: goal rejected or not successful (aborted), contact lost (ground truth out
of contact at any sample after the approach), no twist or a non-zero twist on
/pr2/l_arm_twist after the result; failed runs are counted and listed, not in the
statistics. The paper's figures (docs/design.md section 7) are estimate errors (the paper's
ground truth is the geometric contact point and angle)."""


def parse_args(argv: List[str]):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="experiments:\n" + "\n".join(
                                     f"  {k:30s} {e.label}" for k, e in EXPERIMENTS.items()))
    ap.add_argument("--runs", type=int, default=20, help="runs per experiment (default %(default)s)")
    ap.add_argument("--duration", type=float, default=15.0,
                    help="seconds of regulation / pivoting per run (default %(default)s)")
    ap.add_argument("--experiments", default="all",
                    help="comma-separated subset of the names below (default: all)")
    ap.add_argument("--out", type=Path, default=REPO / "results", help="output directory (default %(default)s)")
    ap.add_argument("--profile", default="paper", help="mock PR2 profile (paper, hard, ideal; default %(default)s)")
    ap.add_argument("--seed", type=int, default=1000, help="base seed: run k uses seed+k (default %(default)s)")
    ap.add_argument("--node-bin", type=Path, default=protocol.NODE_BIN, help="node binary (default %(default)s)")
    ap.add_argument("--node-param", action="append", default=[], metavar="KEY:=VALUE",
                    help="extra node parameter for every experiment (repeatable)")
    ap.add_argument("--node-per", choices=("run", "experiment"), default="run",
                    help="start the node for every run (default: independent runs) or once per "
                         "experiment (the estimator still restarts from estimator.ks_initial at each "
                         "new contact unless estimator.keep_ks is true)")
    ap.add_argument("--realtime", action="store_true",
                    help="run in real time (the node on the system clock, the mock's 1 kHz wall-clock loop, "
                         "input timeouts loosened to " + " ".join(protocol.MACHINE_TIMEOUTS) + "); default: "
                         "lock-step in simulated time (node -p use_sim_time:=true with its default timeouts, "
                         "mock_pr2_node.py --lockstep --gate): reproducible bit for bit from the seeds")
    ap.add_argument("--node-default-timeouts", action="store_true",
                    help="with --realtime: the node's default input timeouts instead of the loosened ones "
                         "(lock-step always uses the defaults)")
    ap.add_argument("--mock-set", action="append", default=[], metavar="KEY=VALUE",
                    help="extra mock --set for every run (repeatable)")
    ap.add_argument("--force-scale", type=float, default=1.0,
                    help="scale the force target drawn from Table I (a soft grasp; default %(default)s)")
    ap.add_argument("--start", default=None, metavar="X_E,Y_E,THETA_E",
                    help="start pose (grasp point in the surface frame [m], hand angle [rad]); default "
                         + ",".join(f"{v:g}" for v in protocol.START_PLANAR))
    ap.add_argument("--dds", action="store_true",
                    help="run the real node binary against the rclpy mock PR2 over DDS (lock-step, or "
                         "--realtime); default: headless, the node's core against the mock's physics in "
                         "one process (target/release/compliant_pivot_headless), the same protocol in "
                         "simulated time")
    ap.add_argument("--fixed-tare", action="store_true",
                    help="headless: tare for a fixed 2 s as the runs over DDS do (the goal at a fixed sim "
                         "time: the same protocol as --dds); default: the node's default tare, the goal "
                         "after it")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="headless: runs in parallel (default: the cores, %(default)s); the results do "
                         "not depend on it")
    ap.add_argument("--headless-bin", type=Path, default=headless.HEADLESS_BIN,
                    help="headless runner binary (default %(default)s)")
    ap.add_argument("--domain", type=int, default=None,
                    help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else random in %d-%d)" % DOMAIN_RANGE)
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be >= 1")
    if not args.duration > 0:
        ap.error("--duration must be > 0")
    if not 0.0 < args.force_scale <= 10.0:
        ap.error("--force-scale must be in (0, 10]")
    if args.experiments == "all":
        args.experiment_list = list(EXPERIMENTS)
    else:
        args.experiment_list = [s.strip() for s in args.experiments.split(",") if s.strip()]
        bad = [s for s in args.experiment_list if s not in EXPERIMENTS]
        if bad:
            ap.error(f"unknown experiment(s) {', '.join(bad)}; known: {', '.join(EXPERIMENTS)}")
    if args.start is None:
        args.start = protocol.START_PLANAR
    else:
        try:
            args.start = tuple(float(v) for v in args.start.split(","))
        except ValueError:
            args.start = ()
        if len(args.start) != 3:
            ap.error("--start takes three numbers: x_e,y_e,theta_e")
    if args.realtime:
        args.dds = True
    if args.jobs < 1:
        ap.error("--jobs must be >= 1")
    args.lockstep = not args.realtime
    if args.lockstep and args.node_per == "experiment":
        ap.error("--node-per experiment: only with --realtime (each lock-step run restarts the sim time)")
    if args.lockstep:
        if args.node_default_timeouts:
            ap.error("--node-default-timeouts: only with --realtime (lock-step runs with the defaults)")
        fixed = protocol.FIXED_TARE if args.dds or args.fixed_tare else ()
        args.node_params = list(protocol.SIM_PARAMS) + list(fixed) + args.node_param
    else:
        args.node_params = ([] if args.node_default_timeouts else list(protocol.MACHINE_TIMEOUTS)) + args.node_param
    if args.dds and not args.node_bin.exists():
        ap.error(f"node binary {args.node_bin} not found: cargo build --release (scripts/demo.sh does it)")
    if not args.dds and not args.headless_bin.exists():
        ap.error(f"headless binary {args.headless_bin} not found: cargo build --release "
                 "(scripts/demo.sh does it)")
    return args


def time_line(args) -> str:
    """The report's line on the run's time and the protocol's instants."""
    at = f"tare at +{protocol.SIM_SETTLE:g} s, goal at +{protocol.SIM_SETTLE + protocol.SIM_TARE:g} s"
    if not args.dds:
        tare = (" (a fixed 2 s tare)" if args.fixed_tare else
                f" or, while the node's default tare runs on, later by {protocol.TARE_WAIT:g} s steps")
        return ("Time: headless, simulated (the node's core and the mock's physics in one process, "
                f"src/headless; {at}{tare}, {args.jobs} job(s))  ")
    if args.lockstep:
        return ("Time: lock-step, simulated (the node with use_sim_time and its default timeouts; the mock "
                f"mock_pr2_node.py --lockstep --gate from sim time {protocol.SIM_START:g} s; {at}, "
                "a fixed 2 s tare)  ")
    return "Time: real time (--realtime)  "


def machine_info() -> Dict[str, str]:
    info = {"uname": " ".join(p for p in platform.uname() if p), "nproc": str(os.cpu_count())}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                             text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        info["git"] = rev + (" (with uncommitted changes)" if dirty else "")
    except Exception:
        pass
    return info


def fmt_run(rec: Dict) -> str:
    t = rec["targets"]
    head = (f"seed {rec['seed']}: x_d={t['x_d']:.4f} theta_d={t['theta_d']:.4f} f_d={t['f_d']:.3f}")
    m = rec.get("metrics") or {}
    if m.get("manipulated"):
        tc = m.get("t_converge")
        body = (f"est |dx_c| {m['final_est_x_c'] * 1e3:.2f} mm |dtheta_c| {m['final_est_theta_c']:.4f} rad "
                f"|df_c| {m['final_est_f_c']:.3f} N; task {m['final_task_x_c'] * 1e3:.2f} mm "
                f"{m['final_task_theta_c']:.4f} rad; k_s {m['final_k_s']:.3f} (true {m['final_gt_k_s']:.3f}); "
                f"converged {'no' if tc is None else f'{tc:.2f} s'}")
    else:
        body = "no regulation/pivoting phase"
    status = "ok" if rec["ok"] else f"FAILED: {rec.get('failure')}"
    return f"{head} -> {status}; {body} [{rec.get('wall_time', 0):.1f} s]"


def mock_line(records: Dict[str, List[Dict]]) -> str:
    stats = [r["mock"] for rs in records.values() for r in rs if r.get("mock")]
    load = os.getloadavg()
    if not stats:
        return f"Mock loop: no statistics. Load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    if any(s.get("headless") for s in stats):
        sim = sum(s["sim_time"] for s in stats)
        wall = sum(s["elapsed"] for s in stats)
        return (f"Headless (the node's core against the mock's physics in Rust, one process a run, "
                f"{len(stats)} runs): {sim:.0f} s of sim time in {wall:.1f} s of the runs' wall time "
                f"({sim / max(wall, 1e-9):.0f}x real time a run). Load average at the end: "
                f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if any(s.get("lockstep") for s in stats):
        ls = [s for s in stats if s.get("lockstep")]
        sim = sum(s["sim_time"] for s in ls)
        wall = sum(s["elapsed"] for s in ls)
        # A run whose node never came up has a mock that stepped no time at all.
        speed = f"{sim / wall:.3f}x real time" if wall > 0 else "no time stepped"
        return (f"Mock in lock-step (simulated time, {len(ls)} runs): {sim:.0f} s of sim time in {wall:.0f} s of "
                f"the mock's wall time ({speed}); steps whose twist did not come within the "
                f"wall bound: {sum(s['step_timeouts'] for s in ls)}; late twists: "
                f"{sum(s['late_twists'] for s in ls)}. Load average at the end: "
                f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    rates = [s["loop_rate"] for s in stats]
    pmax = [s.get("period_max_ms", float("nan")) for s in stats]
    return (f"Mock 1 kHz loop (per run, {len(stats)} runs): achieved rate mean {sum(rates) / len(rates):.1f} Hz, "
            f"min {min(rates):.1f} Hz; longest loop period median {sorted(pmax)[len(pmax) // 2]:.1f} ms, "
            f"worst {max(pmax):.1f} ms; runs in which it fell > 50 ms behind schedule: {sum(1 for s in stats if s['stalls'] > 0)}. "
            f"Load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


# The project's own targets ("beat the paper on the mock"), on the
# mean final errors; checked and reported, not asserted.
TARGETS = [("regulation", "final_est_x_c", 0.001, "mm", 1e3), ("regulation", "final_est_theta_c", 0.01, "rad", 1.0),
           ("regulation", "final_task_x_c", 0.001, "mm", 1e3), ("regulation", "final_task_theta_c", 0.01, "rad", 1.0),
           ("pivoting_adapt", "final_est_theta_c", 0.01, "rad", 1.0)]


def targets_section(summaries: Dict[str, Dict]) -> List[str]:
    lines = ["## Against the project's targets", "",
             "Issue 4: beat the paper on the mock: regulation at most 1 mm and 0.01 rad mean final estimate "
             "error, and the same for the task error; pivoting with adaptation at most 0.01 rad.", "",
             "| experiment | quantity | target | mean | met |", "|---|---|---|---|---|"]
    for key, s in summaries.items():
        exp = EXPERIMENTS[key]
        for kind, metric, limit, unit, scale in TARGETS:
            applies = (exp.mode == "regulation") if kind == "regulation" else (exp.mode == "pivoting" and exp.adapt)
            if not applies:
                continue
            mean = s[metric]["mean"]
            if mean is None:
                lines.append(f"| {exp.label} | {metric} | {limit * scale:g} {unit} | — | no runs |")
                continue
            met = mean <= limit
            verdict = "yes" if met else f"no: {mean / limit:.1f}x the target"
            lines.append(f"| {exp.label} | {metric.replace('final_', '')} | {limit * scale:g} {unit} | "
                         f"{mean * scale:.3g} {unit} | {verdict} |")
    return lines + [""]


def results_markdown(args, summaries: Dict[str, Dict], records: Dict[str, List[Dict]], info: Dict,
                     started: datetime.datetime, wall: Dict[str, float], total: float) -> str:
    rows = [(EXPERIMENTS[k].label, summaries[k], EXPERIMENTS[k].paper) for k in summaries]
    seeds = [args.seed + k for k in range(args.runs)]
    lines = [
        "# Experiments: the paper's protocol against the mock PR2",
        "",
        f"Command: `{' '.join(['scripts/run_experiments.py'] + sys.argv[1:])}`  ",
        f"Date: {started.strftime('%Y-%m-%d %H:%M:%S %Z').strip()} (local time {started.astimezone().isoformat(timespec='seconds')})  ",
        f"Machine: {info.get('uname')}; nproc {info.get('nproc')}; {info.get('cpu', '')}  ",
        f"Code: git {info.get('git', '?')}; node {args.binary.resolve().relative_to(REPO) if args.binary.resolve().is_relative_to(REPO) else args.binary} "
        f"(built {info.get('node_mtime')}, sha256 {info.get('node_sha256')}..., copied before the first run)  ",
        f"Mock profile: `{args.profile}`; start (x_e, y_e, theta_e) = {args.start} (surface frame); "
        f"{args.runs} runs per experiment, {args.duration:g} s of regulation / pivoting after the approach"
        + (f"; force targets scaled by {args.force_scale:g}" if args.force_scale != 1.0 else "") + "  ",
        f"Seeds: {seeds[0]}..{seeds[-1]} (run k: seed {args.seed}+k for the mock's noise and the targets; "
        "the same in every experiment)  ",
        time_line(args),
        f"Node started once per {args.node_per}. Node parameters beyond the experiment's: {' '.join(args.node_params) or 'none'}; "
        f"mock settings: node.ground_truth_every=10 {' '.join(args.mock_set)}  ",
        f"Wall time: {total / 60:.1f} min in all; per experiment: "
        + ", ".join(f"{k} {v / 60:.1f} min" for k, v in wall.items()) + "  ",
        mock_line(records),
        "",
        analysis.markdown_table(rows),
        "",
        DEFINITIONS,
        "",
        "Stiffness at the end of the goal (the mock's spring stiffens, "
        "tau = K0 d (1 + c3 d^2); its secant stiffness tau/d is the value an exact estimator would find):",
        "",
        analysis.stiffness_table(rows),
        "",
    ]
    lines += targets_section(summaries)
    failed = [(k, r) for k in records for r in records[k] if not r["ok"]]
    lines.append("## Failed runs")
    lines.append("")
    if failed:
        for k, r in failed:
            lines.append(f"- {k} run {r['run']} (seed {r['seed']}): {r.get('failure')}")
    else:
        lines.append("None.")
    lines += ["", "## Runs", ""]
    for k in records:
        lines.append(f"### {EXPERIMENTS[k].label} (`{k}`)")
        lines.append("")
        lines.append("| run | seed | x_d | theta_d | f_d | est. x_c [mm] | est. theta_c [rad] | est. f_c [N] "
                     "| task x_c [mm] | task theta_c [rad] | k_s est / true | converged [s] | approach [s] | result |")
        lines.append("|" + "---|" * 14)
        for r in records[k]:
            t = r["targets"]
            m = r.get("metrics") or {}
            if m.get("manipulated"):
                tc = m.get("t_converge")
                cells = [f"{m['final_est_x_c'] * 1e3:.2f}", f"{m['final_est_theta_c']:.4f}",
                         f"{m['final_est_f_c']:.3f}", f"{m['final_task_x_c'] * 1e3:.2f}",
                         f"{m['final_task_theta_c']:.4f}", f"{m['final_k_s']:.3f} / {m['final_gt_k_s']:.3f}",
                         "no" if tc is None else f"{tc:.2f}"]
            else:
                cells = ["—"] * 7
            ap_t = r.get("approach_time")
            lines.append("| " + " | ".join([str(r["run"]), str(r["seed"]), f"{t['x_d']:.4f}", f"{t['theta_d']:.4f}",
                                            f"{t['f_d']:.3f}", *cells, "—" if ap_t is None else f"{ap_t:.1f}",
                                            "ok" if r["ok"] else f"FAILED: {r.get('failure')}"]) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv: List[str]) -> int:
    args = parse_args(argv)
    env = ros_env(args.domain)
    env.setdefault("RUST_LOG", "info")
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    domain = int(env["ROS_DOMAIN_ID"])
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    started = datetime.datetime.now().astimezone()
    info = machine_info()
    seeds = [args.seed + k for k in range(args.runs)]
    print(f"run_experiments: {len(args.experiment_list)} experiment(s) x {args.runs} run(s), "
          f"{args.duration:g} s each, mock profile {args.profile!r}, ROS_DOMAIN_ID={domain}, "
          f"seeds {seeds[0]}..{seeds[-1]}, output {out}", flush=True)

    # A private copy of the node binary, so that a rebuild in the tree while
    # this runs (cargo build replaces target/release/compliant_pivot) cannot
    # give different experiments different nodes.
    bin_dir = out / ".node_bin"
    bin_dir.mkdir(parents=True, exist_ok=True)
    args.binary = args.node_bin if args.dds else args.headless_bin
    node_bin = bin_dir / args.binary.name
    shutil.copy2(args.binary, node_bin)
    info["node_sha256"] = hashlib.sha256(node_bin.read_bytes()).hexdigest()[:16]
    info["node_mtime"] = datetime.datetime.fromtimestamp(args.binary.stat().st_mtime).astimezone().isoformat(
        timespec="seconds")

    if not args.dds:
        args.headless_bin = node_bin
        return finish(args, out, info, started, *run_headless(args, out))

    procs = protocol.Processes(env)

    def on_term(signum, _frame):
        raise KeyboardInterrupt(f"signal {signum}")
    signal.signal(signal.SIGTERM, on_term)
    # Started in the background by a shell (scripts/demo.sh), SIGINT is
    # ignored: take it explicitly.
    signal.signal(signal.SIGINT, signal.default_int_handler)

    cfg = protocol.RunConfig(duration=args.duration, profile=args.profile,
                             mock_extra=tuple(a for s in args.mock_set for a in ("--set", s)),
                             lockstep=args.lockstep, start=args.start, force_scale=args.force_scale)
    client = None
    records: Dict[str, List[Dict]] = {}
    summaries: Dict[str, Dict] = {}
    wall: Dict[str, float] = {}
    t_all = time.time()
    interrupted = False
    try:
        client = protocol.Client(domain)
        for key in args.experiment_list:
            exp = EXPERIMENTS[key]
            exp_dir = out / key
            exp_dir.mkdir(parents=True, exist_ok=True)
            for old in [*exp_dir.glob("run_*.csv"), *exp_dir.glob("run_*.json"), *exp_dir.glob("*.log")]:
                old.unlink()
            t_exp = time.time()
            print(f"\n== {exp.label} ({key}): node {' '.join(exp.param_args())} "
                  f"{' '.join('-p ' + p for p in args.node_params)}", flush=True)
            node_cmd = protocol.node_argv(node_bin, exp, args.node_params)
            node = None
            if args.node_per == "experiment":
                node = procs.start(node_cmd, exp_dir / "node.log")
            recs: List[Dict] = []
            records[key] = recs
            try:
                if node is not None and not client.wait_node(30.0):
                    raise RuntimeError(f"node did not come up in 30 s (exit status {node.poll()}): "
                                       f"see {exp_dir / 'node.log'}")
                for k, seed in enumerate(seeds):
                    if node is not None and node.poll() is not None:
                        rec = {"experiment": key, "run": k, "seed": seed, "targets": protocol.draw_targets(seed, args.force_scale),
                               "ok": False, "failure": f"node exited with status {node.returncode}",
                               "wall_time": 0.0}
                    else:
                        rec = protocol.run_once(client, procs, exp, k, seed, exp_dir, cfg,
                                                node_cmd=node_cmd if node is None else None)
                    recs.append(rec)
                    (exp_dir / f"run_{k}.json").write_text(json.dumps(rec, indent=1, default=str))
                    print(f"[{key} {k + 1}/{args.runs}] {fmt_run(rec)}", flush=True)
            finally:
                if node is not None:
                    procs.stop(node)
                wall[key] = time.time() - t_exp
                summaries[key] = analysis.summarize(recs)
    except KeyboardInterrupt as e:
        interrupted = True
        print(f"\nrun_experiments: interrupted ({e or 'SIGINT'}); stopping the node and the mock", file=sys.stderr, flush=True)
    except RuntimeError as e:
        print(f"run_experiments: error: {e}", file=sys.stderr, flush=True)
        procs.stop_all()
        if client is not None:
            client.close()
        return 2
    finally:
        procs.stop_all()
    if client is not None:
        client.close()
    return finish(args, out, info, started, records, summaries, wall, time.time() - t_all, interrupted)


def run_headless(args, out: Path):
    """Every run headless, ``args.jobs`` at a time, with a progress line."""
    cfg = protocol.RunConfig(duration=args.duration, profile=args.profile,
                             mock_extra=tuple(a for s in args.mock_set for a in ("--set", s)),
                             lockstep=True, start=args.start, force_scale=args.force_scale,
                             fixed_tare=args.fixed_tare)
    seeds = [args.seed + k for k in range(args.runs)]
    tasks, dirs = [], {}
    for key in args.experiment_list:
        exp_dir = out / key
        exp_dir.mkdir(parents=True, exist_ok=True)
        for old in [*exp_dir.glob("run_*.csv"), *exp_dir.glob("run_*.json"), *exp_dir.glob("*.log")]:
            old.unlink()
        dirs[key] = exp_dir
        tasks += [(EXPERIMENTS[key], k, seed, exp_dir, cfg) for k, seed in enumerate(seeds)]
    t_all = time.time()
    done = {"n": 0, "sim": 0.0}

    def progress(rec):
        done["n"] += 1
        done["sim"] += (rec.get("mock") or {}).get("sim_time", 0.0)
        el = time.time() - t_all
        left = el / done["n"] * (len(tasks) - done["n"])
        (dirs[rec["experiment"]] / f"run_{rec['run']}.json").write_text(json.dumps(rec, indent=1, default=str))
        print(f"[{done['n']}/{len(tasks)}] {rec['experiment']} {fmt_run(rec)}; "
              f"{done['sim'] / max(el, 1e-9):.0f} sim s per wall s, about {left:.0f} s left", flush=True)

    interrupted = False
    try:
        recs = headless.run_many(tasks, args.jobs, on_done=progress, extra_params=args.node_param,
                                 binary=args.headless_bin)
    except KeyboardInterrupt:
        interrupted, recs = True, []
    records: Dict[str, List[Dict]] = {key: [r for r in recs if r["experiment"] == key] for key in args.experiment_list}
    summaries = {key: analysis.summarize(rs) for key, rs in records.items()}
    total = time.time() - t_all
    wall = {key: sum(r.get("wall_time", 0.0) for r in rs) / max(args.jobs, 1) for key, rs in records.items()}
    return records, summaries, wall, total, interrupted


def finish(args, out: Path, info: Dict, started, records, summaries, wall, total, interrupted) -> int:
    """The report, the summary and the exit status."""
    summaries = {k: v for k, v in summaries.items() if v["runs"] > 0}
    if not summaries:
        return 130 if interrupted else 2
    md = results_markdown(args, summaries, records, info, started, wall, total)
    (out / "results.md").write_text(md + "\n")
    (out / "summary.json").write_text(json.dumps(
        {"args": {k: str(v) for k, v in vars(args).items()}, "machine": info, "started": started.isoformat(),
         "wall": wall, "total": total, "summaries": summaries}, indent=1, default=str))
    rows = [(EXPERIMENTS[k].label, summaries[k], EXPERIMENTS[k].paper) for k in summaries]
    print("\n" + analysis.markdown_table(rows))
    n_failed = sum(s["runs"] - s["ok"] for s in summaries.values())
    print(f"\n{sum(s['runs'] for s in summaries.values())} runs, {n_failed} failed; "
          f"{total / 60:.1f} min; full report in {out / 'results.md'}", flush=True)
    if interrupted:
        return 130
    return 0 if n_failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
