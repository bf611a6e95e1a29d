#!/usr/bin/env python3
"""Replay one recording with several parameter files and compare them.

    compare_replay.py RECORDING.mcap PARAMS.yaml [PARAMS2.yaml ...]
        [--base FILE ...] [--png OUT.png] [--replay BIN] [-p key:=value ...]

Each PARAMS file runs ``compliant_pivot_replay RECORDING --csv ...
--ros-args [--params-file BASE ...] --params-file PARAMS [-p ...]`` (parameter
files matched as the node matches them: section names against
``/compliant_pivot`` unless ``--node``/``--ns`` say otherwise).  The input
topics are the mock PR2's (``/pr2/l_wrist_ft``, ``/pr2/l_gripper_tool_pose``,
``/pr2/table_tag_pose``) when the recording has them, else the node's
defaults; ``--wrench-topic`` etc. choose others.

Printed per file: the estimate error against the recorded ground truth
(``/pr2/ground_truth``, when present: every ground-truth sample matched to the
replayed state of the same stamp, where both are in contact and the EKF is
initialised) as RMS and largest absolute error of x_c, theta_c, f_c, k_s; and
the NIS of the applied EKF updates (3 measurements: mean, expected 3 for a
consistent filter, and the share inside the two-sided 95 % chi-square(3)
interval [0.216, 9.348]).  The traces (estimates against the truth, NIS) are
plotted side by side into a PNG (``--png``, default RECORDING_compare.png).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Dict, Optional

import numpy as np

REPO = Path(__file__).resolve().parents[1]
MOCK_INPUTS = {"wrench": "/pr2/l_wrist_ft", "ee_pose": "/pr2/l_gripper_tool_pose",
               "surface_pose": "/pr2/table_tag_pose"}
GROUND_TRUTH = "/pr2/ground_truth"
QUANTITIES = ("x_c", "theta_c", "f_c", "k_s")
UNITS = {"x_c": "m", "theta_c": "rad", "f_c": "N", "k_s": "N m/rad"}
NIS_LOW, NIS_HIGH = 0.2158, 9.3484  # chi-square(3), 2.5 % and 97.5 %


def replay_binary(given: Optional[str]) -> Path:
    if given:
        return Path(given)
    for build in ("release", "debug"):
        p = REPO / "target" / build / "compliant_pivot_replay"
        if p.is_file():
            return p
    subprocess.run(["cargo", "build", "--release", "--quiet", "--bin", "compliant_pivot_replay"],
                   cwd=REPO, check=True)
    return REPO / "target" / "release" / "compliant_pivot_replay"


def recording_topics_and_truth(path: Path):
    """(topics in the file, ground truth {stamp_ns: message})."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    truth = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()} if summary else set()
        if GROUND_TRUTH in topics or not summary:
            for _, ch, _, m in reader.iter_decoded_messages(topics=[GROUND_TRUTH]):
                truth[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = m
                topics.add(ch.topic)
    return topics, truth


def read_states(path: Path) -> Dict[str, np.ndarray]:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    cols: Dict[str, np.ndarray] = {}
    if not rows:
        return cols
    for k in rows[0]:
        if k in ("update", "fault"):
            cols[k] = np.array([r[k] for r in rows])
        elif k in ("sec", "nanosec", "mode"):
            cols[k] = np.array([int(r[k]) for r in rows], dtype=np.int64)
        else:
            cols[k] = np.array([float(r[k]) for r in rows])
    cols["stamp_ns"] = cols["sec"] * 1_000_000_000 + cols["nanosec"]
    return cols


def metrics(cols: Dict[str, np.ndarray], truth: Dict) -> Dict:
    out: Dict = {"states": len(cols.get("stamp_ns", []))}
    if not out["states"]:
        return out
    applied = cols["update"] == "applied"
    nis = cols["nis"][applied]
    out["updates"] = int(applied.sum())
    if nis.size:
        out["nis_mean"] = float(np.mean(nis))
        out["nis_median"] = float(np.median(nis))
        out["nis_in95"] = float(np.mean((nis >= NIS_LOW) & (nis <= NIS_HIGH)))
    if truth:
        idx = {int(s): i for i, s in enumerate(cols["stamp_ns"])}
        pairs = [(idx[s], g) for s, g in truth.items() if s in idx]
        use = [(i, g) for i, g in pairs if g.in_contact and cols["initialised"][i] > 0 and cols["in_contact"][i] > 0]
        out["truth_matched"] = len(pairs)
        out["truth_used"] = len(use)
        for q in QUANTITIES:
            if use:
                e = np.array([cols[q][i] - getattr(g, q) for i, g in use])
                out[f"rms_{q}"] = float(np.sqrt(np.mean(e * e)))
                out[f"max_{q}"] = float(np.max(np.abs(e)))
    return out


def fmt(v, digits=4) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}g}"


def plot(runs, truth, png: Path, title: str):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(runs)
    fig, axes = plt.subplots(len(QUANTITIES) + 1, n, figsize=(4.8 * n, 11), sharex="col", squeeze=False)
    t0 = min(float(c["stamp_ns"][0]) for _, c, _ in runs if len(c.get("stamp_ns", [])))
    gt_t = np.array(sorted(truth)) if truth else np.array([])
    for j, (name, cols, m) in enumerate(runs):
        if not len(cols.get("stamp_ns", [])):
            continue
        t = (cols["stamp_ns"] - t0) * 1e-9
        ok = cols["initialised"] > 0
        for r, q in enumerate(QUANTITIES):
            ax = axes[r][j]
            ax.plot(t, np.where(ok, cols[q], np.nan), lw=0.8, label="estimate")
            if gt_t.size:
                g = np.array([getattr(truth[s], q) if truth[s].in_contact else np.nan for s in gt_t])
                ax.plot((gt_t - t0) * 1e-9, g, "k", lw=0.8, alpha=0.7, label="truth")
            ax.set_ylabel(f"{q} [{UNITS[q]}]")
            if r == 0:
                ax.set_title(f"{name}\nrms x_c {fmt(m.get('rms_x_c'), 3)} m, NIS mean {fmt(m.get('nis_mean'), 3)}",
                             fontsize=9)
                ax.legend(fontsize=7, loc="best")
        ax = axes[-1][j]
        applied = cols["update"] == "applied"
        ax.semilogy(t[applied], np.maximum(cols["nis"][applied], 1e-6), ".", ms=1)
        for y in (NIS_LOW, NIS_HIGH):
            ax.axhline(y, color="r", lw=0.6, ls="--")
        ax.set_ylabel("NIS")
        ax.set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("recording", type=Path)
    ap.add_argument("params", nargs="+", type=Path, help="parameter files, one replay each")
    ap.add_argument("--base", action="append", default=[], type=Path,
                    help="parameter file loaded before each PARAMS (e.g. config/default.yaml; repeatable)")
    ap.add_argument("-p", dest="overrides", action="append", default=[], metavar="KEY:=VALUE",
                    help="parameter override for every replay (repeatable)")
    ap.add_argument("--png", type=Path, default=None)
    ap.add_argument("--replay", default=None, help="the compliant_pivot_replay binary")
    ap.add_argument("--wrench-topic")
    ap.add_argument("--ee-pose-topic")
    ap.add_argument("--surface-pose-topic")
    ap.add_argument("--keep", type=Path, default=None, help="keep each replay's CSV in this directory")
    args = ap.parse_args(argv)

    binary = replay_binary(args.replay)
    topics, truth = recording_topics_and_truth(args.recording)
    chosen = {}
    for key, given in (("wrench", args.wrench_topic), ("ee_pose", args.ee_pose_topic),
                       ("surface_pose", args.surface_pose_topic)):
        if given:
            chosen[key] = given
        elif MOCK_INPUTS[key] in topics:
            chosen[key] = MOCK_INPUTS[key]
    topic_args = []
    for key, t in chosen.items():
        topic_args += [f"--{key.replace('_', '-')}-topic", t]

    runs = []
    workdir = args.keep or Path(tempfile.mkdtemp(prefix="compare_replay_"))
    workdir.mkdir(parents=True, exist_ok=True)
    for i, params in enumerate(args.params):
        out = workdir / f"{i:02d}_{params.stem}.csv"
        ros = []
        for b in args.base:
            ros += ["--params-file", str(b)]
        ros += ["--params-file", str(params)]
        for o in args.overrides:
            ros += ["-p", o]
        cmd = [str(binary), str(args.recording), "--csv", str(out), *topic_args, "--ros-args", *ros]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            print(f"{params}: replay failed (exit {r.returncode}):\n{r.stderr.strip()}", file=sys.stderr)
            return 1
        summary = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""
        cols = read_states(out)
        runs.append((params.name, cols, metrics(cols, truth)))
        print(f"{params}: {summary.split(': ', 2)[-1]}")

    print()
    head = ["params", "states", "EKF updates", "NIS mean", "NIS median", "NIS in 95 %"]
    if truth:
        head += ["truth used"] + [f"rms/max {q} [{UNITS[q]}]" for q in QUANTITIES]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name, _, m in runs:
        row = [name, str(m["states"]), str(m.get("updates", 0)), fmt(m.get("nis_mean")),
               fmt(m.get("nis_median")), fmt(100 * m["nis_in95"], 3) + " %" if "nis_in95" in m else "-"]
        if truth:
            row += [f"{m.get('truth_used', 0)}/{m.get('truth_matched', 0)}"]
            row += [f"{fmt(m.get(f'rms_{q}'))} / {fmt(m.get(f'max_{q}'))}" for q in QUANTITIES]
        print("| " + " | ".join(row) + " |")
    if not truth:
        print(f"(no {GROUND_TRUTH} in the recording: no estimate error)")
    png = args.png or args.recording.with_name(args.recording.stem + "_compare.png")
    plot(runs, truth, png, f"{args.recording.name}: replayed with {len(runs)} parameter file(s)")
    print(f"plot: {png}")
    if args.keep is None:
        for f in workdir.iterdir():
            f.unlink()
        os.rmdir(workdir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
