#!/usr/bin/env python3
"""How slow a twist consumer the default gains tolerate: the paper's goals
(regulation and pivoting, the default estimator, Table I targets), headless,
on the mock PR2 with its consumer model (scripts/mock_pr2/consumer.py: the
arm acts on a twist ``consumer_delay`` after it arrived and takes a new one
at ``consumer_rate``), sweeping the delay, the rate and the arm's own lag.

    .venv/bin/python scripts/consumer_limits.py [--seeds 3] [--duration 15] [--jobs N] [--out FILE]

A setting is *tolerated* when every run succeeds, keeps contact and ends
with the mean final task error within 2 mm and 0.01 rad (the robustness
table's targets). Prints (and with ``--out`` writes) a markdown table and
the largest delay, the largest lag and the lowest rate tolerated.
Exit status 0, or 2 on a bad argument.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from experiments import headless, protocol
from experiments.protocol import EXPERIMENTS

EXPS = ("regulation_default", "pivoting_default")
TARGET_X, TARGET_THETA = 0.002, 0.01
# (label, mock --set values); the first row is the reference.
SWEEP: List[Tuple[str, Tuple[str, ...]]] = (
    [("reference (every step, no delay, lag 30 ms)", ())]
    + [(f"delay {d * 1e3:g} ms", (f"node.consumer_delay={d}",)) for d in (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0)]
    + [(f"rate {r:g} Hz", (f"node.consumer_rate={r}",)) for r in (100.0, 50.0, 20.0, 10.0, 5.0, 2.0, 1.0)]
    + [(f"arm lag {lag * 1e3:g} ms", (f"physics.lag_tau={lag}",)) for lag in (0.1, 0.2, 0.5, 1.0, 2.0)]
    + [("Servo-like: 100 Hz, 20 ms", ("node.consumer_rate=100.0", "node.consumer_delay=0.02"))]
)


def run_setting(sets: Sequence[str], seeds: Sequence[int], duration: float, jobs: int, out: Path,
                binary: Path) -> Dict[str, List[Dict]]:
    cfg = protocol.RunConfig(duration=duration, mock_extra=tuple(a for s in sets for a in ("--set", s)),
                             lockstep=True)
    tasks = [(EXPERIMENTS[key], k, seed, out, cfg) for key in EXPS for k, seed in enumerate(seeds)]
    recs = headless.run_many(tasks, jobs, binary=binary)
    return {key: [r for r in recs if r["experiment"] == key] for key in EXPS}


def verdict(recs: List[Dict]) -> Tuple[bool, str, str]:
    ok = [r for r in recs if r.get("ok")]
    if len(ok) < len(recs):
        why = next((r.get("failure") for r in recs if not r.get("ok")), "")
        return False, f"{len(ok)}/{len(recs)} ok", str(why)[:80]
    x = float(np.mean([r["metrics"]["final_task_x_c"] for r in ok]))
    th = float(np.mean([r["metrics"]["final_task_theta_c"] for r in ok]))
    good = x <= TARGET_X and th <= TARGET_THETA
    return good, f"{len(ok)}/{len(recs)} ok", f"{x * 1e3:.2f} mm / {th:.4f} rad"


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--headless-bin", type=Path, default=headless.HEADLESS_BIN)
    ap.add_argument("--out", type=Path, default=None, help="write the markdown table here")
    args = ap.parse_args(argv)
    if args.seeds < 1 or not args.headless_bin.exists():
        ap.error("--seeds >= 1, and the headless binary built (cargo build --release)")
    seeds = [args.seed + k for k in range(args.seeds)]
    t0 = time.time()
    lines = [f"Headless, the mock PR2's paper profile, {args.seeds} seeds x regulation and pivoting, "
             f"{args.duration:g} s after the approach, the default estimator and gains; tolerated: every run "
             f"succeeds and the mean final task error is within {TARGET_X * 1e3:g} mm and {TARGET_THETA:g} rad.",
             "", "| consumer | regulation | task error | pivoting | task error | tolerated |", "|---|---|---|---|---|---|"]
    tolerated: Dict[str, bool] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, sets in SWEEP:
            res = run_setting(sets, seeds, args.duration, args.jobs, Path(tmp), args.headless_bin)
            cells, good = [], True
            for key in EXPS:
                g, runs, err = verdict(res[key])
                good &= g
                cells += [runs, err]
            tolerated[label] = good
            lines.append(f"| {label} | " + " | ".join(cells) + f" | {'yes' if good else 'no'} |")
            print(lines[-1], flush=True)

    def limit(prefix: str, pick):
        ok = [lab for lab, g in tolerated.items() if lab.startswith(prefix) and g]
        return pick(ok) if ok else "none"

    def value(lab: str) -> float:
        return float(lab.split()[-2])

    lines += ["", f"Largest delay tolerated: {limit('delay', lambda ls: max(ls, key=value))}; "
              f"lowest rate: {limit('rate', lambda ls: min(ls, key=value))}; "
              f"largest arm lag: {limit('arm lag', lambda ls: max(ls, key=value))}. "
              f"{len(SWEEP) * len(EXPS) * args.seeds} runs, {time.time() - t0:.0f} s of wall time."]
    text = "\n".join(lines) + "\n"
    print(lines[-1])
    if args.out is not None:
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
