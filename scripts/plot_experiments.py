#!/usr/bin/env python3
"""Plots of the experiments recorded by scripts/run_experiments.py, like the
paper's figures 9-12: for each experiment, the error traces of every run
(thin) and their mean (thick) against time since the end of the approach:
estimate error (x_hat - x_true) and task error (x_true - x_d) of x_c and
theta_c.  Also an overview: the mean absolute errors of all experiments on
one figure.

    .venv/bin/python scripts/plot_experiments.py [--results results] [--out results/plots]
        [--docs docs --docs-figures overview,pivoting_default]

One PNG per experiment (<out>/<experiment>.png) and <out>/overview.png;
--docs copies the chosen figures to that directory (for the README), as
experiments_<name>.png, and <results>/results.md beside them as results.md
with the figures appended.
Runs that failed are drawn dashed red and left out of the mean.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Dict, List

import matplotlib
import numpy as np

from experiments import analysis
from experiments.protocol import EXPERIMENTS, REPO

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

PANELS = [("est_x_c", 1e3, "estimate error x_c [mm]"), ("est_theta_c", 1.0, "estimate error theta_c [rad]"),
          ("task_x_c", 1e3, "task error x_c [mm]"), ("task_theta_c", 1.0, "task error theta_c [rad]")]


def load_runs(exp_dir: Path) -> List[Dict]:
    runs = []
    for js in sorted(exp_dir.glob("run_*.json"), key=lambda p: int(p.stem.split("_")[1])):
        rec = json.loads(js.read_text())
        csv = js.with_suffix(".csv")
        if not csv.exists():
            runs.append({"rec": rec, "cols": None})
            continue
        cols = analysis.read_csv(csv)
        runs.append({"rec": rec, "cols": cols})
    return runs


def traces(run: Dict):
    cols = run["cols"]
    if cols is None:
        return None
    m = analysis.manip_mask(cols, run["rec"].get("t_end"))
    if not m.any():
        return None
    err = analysis.errors(cols)
    return cols["t"][m], {k: v[m] for k, v in err.items()}


def mean_on_grid(items, key, grid, absolute=False):
    ys = []
    for t, e in items:
        y = np.abs(e[key]) if absolute else e[key]
        ok = np.isfinite(y)
        if ok.sum() < 2:
            continue
        yi = np.interp(grid, t[ok], y[ok], left=np.nan, right=np.nan)
        ys.append(yi)
    if not ys:
        return None
    with np.errstate(all="ignore"):
        return np.nanmean(np.vstack(ys), axis=0)


def plot_experiment(key: str, runs: List[Dict], out: Path) -> Path:
    exp = EXPERIMENTS.get(key)
    label = exp.label if exp else key
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    good, t_max = [], 0.0
    n_fail = 0
    for run in runs:
        tr = traces(run)
        if tr is None:
            n_fail += 0 if run["rec"].get("ok") else 1
            continue
        t, e = tr
        t_max = max(t_max, float(t[-1]))
        ok = run["rec"].get("ok")
        for ax, (k, scale, _title) in zip(axes.flat, PANELS):
            if ok:
                ax.plot(t, e[k] * scale, color="0.6", lw=0.6)
            else:
                ax.plot(t, e[k] * scale, color="tab:red", lw=0.7, ls="--")
        if ok:
            good.append(tr)
        else:
            n_fail += 1
    grid = np.arange(0.0, t_max + 1e-9, 0.01)
    for ax, (k, scale, title) in zip(axes.flat, PANELS):
        mean = mean_on_grid(good, k, grid) if len(grid) else None
        if mean is not None:
            ax.plot(grid, mean * scale, color="k", lw=2.2, label=f"mean of {len(good)} runs")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time since the end of the approach [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    n = len(runs)
    sub = f"{n} runs" + (f", {n_fail} failed (red, dashed; not in the mean)" if n_fail else "")
    fig.suptitle(f"{label}: error traces ({sub})", fontsize=12)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{key}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_overview(all_runs: Dict[str, List[Dict]], out: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    styles = {"regulation": "-", "pivoting": "--"}
    for i, (key, runs) in enumerate(all_runs.items()):
        good = [tr for r in runs if r["rec"].get("ok") and (tr := traces(r)) is not None]
        if not good:
            continue
        t_max = max(float(t[-1]) for t, _ in good)
        grid = np.arange(0.0, t_max + 1e-9, 0.01)
        exp = EXPERIMENTS.get(key)
        ls = styles.get(exp.mode if exp else "", "-")
        for ax, (k, scale) in zip(axes, (("est_x_c", 1e3), ("est_theta_c", 1.0))):
            m = mean_on_grid(good, k, grid, absolute=True)
            if m is not None:
                ax.plot(grid, m * scale, ls=ls, lw=1.8, color=f"C{i}",
                        label=f"{exp.label if exp else key} ({len(good)})")
    axes[0].set_ylabel("mean |x_c estimate error| [mm]")
    axes[1].set_ylabel("mean |theta_c estimate error| [rad]")
    for ax in axes:
        ax.set_yscale("log")
        ax.set_xlabel("time since the end of the approach [s]")
        ax.grid(alpha=0.3, which="both")
    axes[1].legend(fontsize=7.5, loc="best")
    fig.suptitle("Estimate error against the mock's ground truth, mean over the successful runs", fontsize=11)
    fig.tight_layout()
    path = out / "overview.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: List[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", type=Path, default=REPO / "results", help="run_experiments.py --out (default %(default)s)")
    ap.add_argument("--out", type=Path, default=None, help="plot directory (default <results>/plots)")
    ap.add_argument("--docs", type=Path, default=None, help="copy the --docs-figures there (e.g. docs)")
    ap.add_argument("--docs-figures", default="overview,pivoting_default",
                    help="comma-separated figure names to copy (default %(default)s)")
    args = ap.parse_args(argv)
    out = args.out or args.results / "plots"
    all_runs: Dict[str, List[Dict]] = {}
    keys = [k for k in EXPERIMENTS if (args.results / k).is_dir()]
    keys += sorted(p.name for p in args.results.iterdir() if p.is_dir() and p.name not in EXPERIMENTS
                   and p.name != out.name and any(p.glob("run_*.json"))) if args.results.is_dir() else []
    if not keys:
        print(f"plot_experiments: no experiments under {args.results}", file=sys.stderr)
        return 2
    for key in keys:
        runs = load_runs(args.results / key)
        if not runs:
            continue
        all_runs[key] = runs
        print(f"plot_experiments: {plot_experiment(key, runs, out)}")
    print(f"plot_experiments: {plot_overview(all_runs, out)}")
    if args.docs:
        args.docs.mkdir(parents=True, exist_ok=True)
        copied = []
        for name in [s.strip() for s in args.docs_figures.split(",") if s.strip()]:
            src = out / f"{name}.png"
            if src.exists():
                dst = args.docs / f"experiments_{name}.png"
                shutil.copyfile(src, dst)
                copied.append((name, dst))
                print(f"plot_experiments: copied {src} -> {dst}")
            else:
                print(f"plot_experiments: {src} not found (not copied)", file=sys.stderr)
        md = args.results / "results.md"
        if md.exists():
            text = md.read_text().rstrip() + "\n\n## Plots\n\n"
            for name, dst in copied:
                label = EXPERIMENTS[name].label if name in EXPERIMENTS else "all experiments"
                text += f"![{label}]({dst.name})\n\n"
            text += ("All figures (one per experiment, every run thin, the mean thick): "
                     "`scripts/plot_experiments.py` writes them to results/plots/.\n")
            (args.docs / "results.md").write_text(text)
            print(f"plot_experiments: wrote {args.docs / 'results.md'} (from {md})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
