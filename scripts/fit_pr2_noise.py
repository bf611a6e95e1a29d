#!/usr/bin/env python3
"""Fit the wrist F/T noise of the authors' real PR2 recording (a ROS 1 bag).

Usage: fit_pr2_noise.py BAG [--output FILE] [--list]

  BAG       the authors' recording, Manipulation_Experiment_1.bag (it is not in
            this repository; the fit it gave is tests/data/pr2_recording_noise.yaml)
  --output  default tests/data/pr2_recording_noise.yaml in the repository
  --list    only list the bag's topics, types and message counts

The bag holds one topic, ``/realtime_loop/dexterous_manipulation/feedback``
(``pr2_cartesian_controllers/ManipulationControllerActionFeedback``, ~48.7 Hz,
~20 s), whose feedback carries the measured force ``f_e`` and torque
``tau_e`` (geometry_msgs/Point each) next to the authors' estimates.  The
first message is all zeros (the controller before its first sample) and is
dropped; so is any other all-zero wrench.

Method: per channel [fx fy fz tx ty tz], the residual about a centred
9-sample moving average (samples 4 .. n-5, where the window is complete).
For white noise of covariance S the residual x_k - mean(x_{k-4..k+4}) has
covariance (1 - 1/9) S = 8/9 S, so the residuals' sample covariance is
multiplied by 9/8.  The moving average removes the slow signal (the run's
force and torque changes over ~0.2 s); what it leaves is the per-sample
noise at the recording's rate.  As a whiteness check the residuals' lag-1
autocorrelation is written too: white noise gives -10/72 = -0.139 for this
residual (not 0), so values near -0.14 mean white at 48.7 Hz.

Frame: the bag's header.frame_id is empty.  ``f_e`` and ``tau_e`` are the
wrench at the end effector (the grasp point) as the controller reports it,
in its end-effector axes: ``torque_c`` (the grasp-axis torque) equals
``tau_e.y`` to 6e-4 N m.  The covariance is written in that frame; the mock
(noise_profile "pr2_recording") applies it at the grasp point in the ee
frame (noise_covariance_frame "grasp") and maps it to the sensor.

Needs numpy and rosbags (scripts/requirements-ros.txt).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUTPUT = REPO / "tests" / "data" / "pr2_recording_noise.yaml"
CHANNELS = ["fx", "fy", "fz", "tx", "ty", "tz"]
WINDOW = 9

# What an outside reviewer reported for this bag (for the comparison printed).
REVIEWER = {
    "corr": {("fz", "ty"): 0.77, ("fy", "fz"): -0.49, ("fx", "tx"): 0.28},
    "std": [0.12, 0.064, 0.079, 0.006, 0.007, 0.010],
}


def list_topics(bag: Path) -> None:
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        print(f"{bag.name}: {reader.duration * 1e-9:.2f} s, {reader.message_count} messages")
        for c in reader.connections:
            print(f"  {c.topic}  {c.msgtype}  {c.msgcount}")


def read_wrenches(bag: Path):
    """(topic, stamps [s], wrenches n x 6) of the topic whose messages carry
    f_e and tau_e (the feedback of the authors' controller)."""
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if "feedback" in c.topic or "Feedback" in c.msgtype]
        if not conns:
            raise SystemExit(f"{bag}: no feedback topic (have: {', '.join(c.topic for c in reader.connections)})")
        topics = sorted({c.topic for c in conns})
        if len(topics) != 1:
            raise SystemExit(f"{bag}: several feedback topics {topics}; pick one")
        stamps, rows = [], []
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            fb = getattr(msg, "feedback", msg)
            if not (hasattr(fb, "f_e") and hasattr(fb, "tau_e")):
                raise SystemExit(f"{conn.topic} ({conn.msgtype}) has no f_e / tau_e")
            w = [fb.f_e.x, fb.f_e.y, fb.f_e.z, fb.tau_e.x, fb.tau_e.y, fb.tau_e.z]
            if not any(w):
                continue                      # the controller's zero sample before the first reading
            st = msg.header.stamp
            stamps.append(st.sec + st.nanosec * 1e-9 if (st.sec or st.nanosec) else t_ns * 1e-9)
            rows.append(w)
    return topics[0], np.asarray(stamps), np.asarray(rows, dtype=float)


def fit(W: np.ndarray, window: int = WINDOW):
    """Covariance (corrected for the moving average), residuals' lag-1
    autocorrelation, number of residuals."""
    h = window // 2
    kernel = np.ones(window) / window
    ma = np.column_stack([np.convolve(W[:, j], kernel, mode="valid") for j in range(W.shape[1])])
    resid = W[h:len(W) - h] - ma
    cov = np.cov(resid, rowvar=False, ddof=1) * (window / (window - 1.0))
    lag1 = [float(np.corrcoef(resid[:-1, j], resid[1:, j])[0, 1]) for j in range(W.shape[1])]
    return cov, lag1, len(resid)


def _row(values, fmt="{:.6e}"):
    return "[" + ", ".join(fmt.format(v) for v in values) + "]"


def write_yaml(path: Path, bag: Path, topic: str, rate: float, n: int, n_resid: int,
               cov: np.ndarray, lag1) -> None:
    std = np.sqrt(np.diag(cov))
    corr = cov / np.outer(std, std)
    lines = [
        "# Wrist F/T noise of the authors' real PR2 recording, fitted by",
        "# scripts/fit_pr2_noise.py (regenerate with it; do not edit by hand).",
        "# Residuals about a centred 9-sample moving average, covariance x 9/8",
        "# (the residual of a 9-point average of white noise has variance 8/9 sigma^2).",
        "# Frame: the wrench at the end effector (grasp point) as the controller",
        "# reports it, in its end-effector axes (f_e, tau_e of the feedback;",
        "# header.frame_id is empty; tau_e.y = torque_c, the grasp-axis torque).",
        "# Units: N and N m; covariance in N^2, N^2 m, N^2 m^2.",
        f"source: {bag.name}",
        f"topic: {topic}",
        "fields: [feedback.f_e.x, feedback.f_e.y, feedback.f_e.z, feedback.tau_e.x, feedback.tau_e.y, feedback.tau_e.z]",
        "frame: grasp       # at the grasp point, end-effector axes (mock: noise_covariance_frame grasp)",
        f"rate_hz: {rate:.3f}",
        f"samples: {n}          # non-zero wrench samples",
        f"residuals: {n_resid}        # samples with a complete 9-sample window",
        f"moving_average_window: {WINDOW}",
        f"channels: [{', '.join(CHANNELS)}]",
        "# 6x6, row-major, rows/columns in the channel order",
        "covariance:",
    ]
    lines += [f"  - {_row(r)}" for r in cov]
    lines += ["std: " + _row(std, "{:.5f}") + "   # N, N, N, N m, N m, N m",
              "correlation:"]
    lines += [f"  - {_row(r, '{:+.3f}')}" for r in corr]
    lines += ["# lag-1 autocorrelation of the residuals; white noise gives -0.139 here",
              "residual_lag1_autocorrelation: " + _row(lag1, "{:+.3f}")]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    ap.add_argument("--list", action="store_true", help="list topics and types only")
    args = ap.parse_args(argv)
    if not args.bag.exists():
        print(f"fit_pr2_noise.py: {args.bag} not found", file=sys.stderr)
        return 2
    list_topics(args.bag)
    if args.list:
        return 0
    topic, stamps, W = read_wrenches(args.bag)
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    cov, lag1, n_resid = fit(W)
    write_yaml(args.output, args.bag, topic, rate, len(W), n_resid, cov, lag1)
    std = np.sqrt(np.diag(cov))
    corr = cov / np.outer(std, std)
    print(f"{topic}: {len(W)} samples at {rate:.2f} Hz -> {args.output}")
    print("std        " + "  ".join(f"{c}={s:.4f}" for c, s in zip(CHANNELS, std)))
    print("reviewer   " + "  ".join(f"{c}={s:.4f}" for c, s in zip(CHANNELS, REVIEWER["std"])))
    for (a, b), r in REVIEWER["corr"].items():
        i, j = CHANNELS.index(a), CHANNELS.index(b)
        print(f"corr {a}/{b}: {corr[i, j]:+.3f} (reviewer {r:+.2f})")
    print("residual lag-1 autocorrelation " + " ".join(f"{v:+.3f}" for v in lag1)
          + f" (white: {-10 / 72:+.3f})")
    if not math.isfinite(float(cov.sum())):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
