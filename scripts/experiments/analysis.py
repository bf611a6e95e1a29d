"""Metrics of the experiments: pure numpy, no rclpy (tested offline).

A run is recorded as two time series, the node's ``~/state`` (ContactState,
100 Hz) and the mock's ``/pr2/ground_truth`` (GroundTruth), both stamped with
the wrench sample they belong to.  ``join`` puts the ground truth beside each
state sample (linear interpolation in the stamp; ``in_contact`` of the
nearest sample) and measures time from the start of regulation / pivoting
(the first state in mode REGULATE or PIVOT, i.e. the end of the approach).

Definitions (documented in results.md as well):

- estimate error: ``x_hat - x_true`` for x_c, theta_c, f_c (and k_s against
  the mock's effective secant stiffness tau/deflection);
- task error: ``x_true - x_d`` for x_c, theta_c, f_c (f_c not for pivoting:
  the pivoting controller does not control the force);
- final error: the absolute value of the error averaged over the last
  ``FINAL_WINDOW`` seconds of the goal (20 samples at 100 Hz; averaging only
  removes the sample-to-sample estimate noise, not a bias);
- time to converge: the time from the start of regulation / pivoting after
  which ``|theta_true - theta_d| < CONV_THETA`` and ``|x_true - x_d| <
  CONV_X`` hold until the end of the goal; "not converged" if they do not
  hold at the end;
- contact kept: the ground truth is in contact at every sample from the
  start of regulation / pivoting to the end of the goal;
- zero twist: every /pr2/l_arm_twist received in a window after the result
  is exactly zero (at least one received).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Dict, Iterable, Mapping, NamedTuple, Optional, Sequence

import numpy as np

FINAL_WINDOW = 0.2   # s
CONV_THETA = 0.02    # rad
CONV_X = 0.002       # m

MODE_REGULATE, MODE_PIVOT = 2, 3

# The records of a run: one ContactState (client.state_row) and one
# GroundTruth (client.gt_row) sample each, read by name.  The field order
# is the order of the CSV's columns (CSV_FIELDS) and of the headless
# runner's JSON arrays (src/headless: decoded with ``StateRow._make``).

class StateRow(NamedTuple):
    """One ``~/state`` sample (ContactState): the estimate (x_c, theta_c,
    f_c, k_s) and the diagonal of its covariance, the measured end effector
    (x_e, y_e, theta_e) and wrench (f_e, tau_e), the NIS, the targets (x_d,
    theta_d, f_d), the commanded twist, the flags (1.0 / 0.0) and the fault."""
    stamp: float
    mode: int
    x_c: float
    theta_c: float
    f_c: float
    k_s: float
    var_x_c: float
    var_theta_c: float
    var_f_c: float
    var_k_s: float
    x_e: float
    y_e: float
    theta_e: float
    f_e: float
    tau_e: float
    nis: float
    x_d: float
    theta_d: float
    f_d: float
    cmd_x: float
    cmd_y: float
    cmd_theta: float
    in_contact: float
    saturated: float
    force_guard: float
    initialised: float
    fault: str


class GtRow(NamedTuple):
    """One ``/pr2/ground_truth`` sample (GroundTruth): the true contact, the
    mock's effective secant stiffness, the grasp point and the deflection."""
    stamp: float
    in_contact: float
    x_c: float
    theta_c: float
    f_c: float
    k_s: float
    x_e: float
    y_e: float
    theta_e: float
    deflection: float


STATE_FIELDS = list(StateRow._fields)
GT_FIELDS = list(GtRow._fields)
STRING_FIELDS = {"fault"}

CSV_FIELDS = (["t"] + STATE_FIELDS + ["gt_" + f for f in GT_FIELDS[1:]])

QUANTITIES = ("x_c", "theta_c", "f_c")


def join(state_rows: Sequence[StateRow], gt_rows: Sequence[GtRow]) -> Dict[str, np.ndarray]:
    """Columns of the run: the state fields, ``gt_*`` beside each state
    sample, and ``t`` [s] from the start of regulation / pivoting (the stamp
    of the first state in mode REGULATE or PIVOT; NaN-free: if there is none,
    ``t`` counts from the first sample and ``manip_start`` is None)."""
    cols: Dict[str, np.ndarray] = {}
    n = len(state_rows)
    for f in STATE_FIELDS:
        if f in STRING_FIELDS:
            cols[f] = np.array([getattr(r, f) for r in state_rows], dtype=object)
        else:
            cols[f] = np.array([float(getattr(r, f)) for r in state_rows], dtype=float)
    st = cols["stamp"] if n else np.zeros(0)
    # The ground truth by field, in stamp order.
    g = {f: np.array([float(getattr(r, f)) for r in gt_rows], dtype=float) for f in GT_FIELDS}
    if len(gt_rows):
        order = np.argsort(g["stamp"], kind="stable")
        g = {f: v[order] for f, v in g.items()}
    g_st = g["stamp"]
    for f in GT_FIELDS[1:]:
        if len(g_st) == 0 or n == 0:
            cols["gt_" + f] = np.full(n, np.nan)
        elif f == "in_contact":
            idx = np.clip(np.searchsorted(g_st, st), 0, len(g_st) - 1)
            prev = np.clip(idx - 1, 0, len(g_st) - 1)
            nearest = np.where(np.abs(g_st[prev] - st) <= np.abs(g_st[idx] - st), prev, idx)
            cols["gt_" + f] = g[f][nearest]
        else:
            cols["gt_" + f] = np.interp(st, g_st, g[f])
    start = manip_start(cols)
    t0 = start if start is not None else (st[0] if n else 0.0)
    cols["t"] = st - t0
    return cols


def manip_start(cols: Mapping[str, np.ndarray]) -> Optional[float]:
    mode = cols["mode"]
    idx = np.flatnonzero((mode == MODE_REGULATE) | (mode == MODE_PIVOT))
    return float(cols["stamp"][idx[0]]) if len(idx) else None


def write_csv(path: Path, cols: Mapping[str, np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(cols["t"])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_FIELDS)
        for i in range(n):
            row = []
            for f in CSV_FIELDS:
                v = cols[f][i]
                if f in STRING_FIELDS:
                    row.append(v)
                elif f == "stamp":
                    row.append(f"{v:.6f}")
                elif f in ("mode", "in_contact", "saturated", "force_guard", "initialised", "gt_in_contact"):
                    row.append("" if not math.isfinite(v) else str(int(v)))
                else:
                    row.append(f"{v:.7g}")
            w.writerow(row)


def read_csv(path: Path) -> Dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        r = csv.reader(fh)
        header = next(r)
        rows = list(r)
    cols: Dict[str, np.ndarray] = {}
    for j, f in enumerate(header):
        if f in STRING_FIELDS:
            cols[f] = np.array([row[j] for row in rows], dtype=object)
        else:
            cols[f] = np.array([float(row[j]) if row[j] != "" else np.nan for row in rows], dtype=float)
    return cols


def manip_mask(cols: Mapping[str, np.ndarray], t_end: Optional[float] = None) -> np.ndarray:
    """Samples of the regulation / pivoting phase (t >= 0, up to t_end)."""
    t = cols["t"]
    m = (t >= 0.0) & ((cols["mode"] == MODE_REGULATE) | (cols["mode"] == MODE_PIVOT))
    if t_end is not None:
        m &= t <= t_end + 1e-9
    return m


def errors(cols: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """Signed error traces: est_<q> = x_hat - x_true, task_<q> = x_true - x_d."""
    out = {}
    for q in QUANTITIES:
        out["est_" + q] = cols[q] - cols["gt_" + q]
        out["task_" + q] = cols["gt_" + q] - cols[q.replace("_c", "_d")]
    out["est_k_s"] = cols["k_s"] - cols["gt_k_s"]
    return out


def convergence_time(t: np.ndarray, task_x: np.ndarray, task_theta: np.ndarray,
                     tol_x: float = CONV_X, tol_theta: float = CONV_THETA) -> Optional[float]:
    """Time after which |task_x| < tol_x and |task_theta| < tol_theta hold to
    the end (t[0] if always); None if they do not hold at the last sample."""
    if len(t) == 0:
        return None
    inside = (np.abs(task_x) < tol_x) & (np.abs(task_theta) < tol_theta)
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    if len(outside) == 0:
        return float(max(t[0], 0.0))
    return float(t[outside[-1] + 1])


def run_metrics(cols: Mapping[str, np.ndarray], mode: str, t_end: Optional[float] = None) -> Dict:
    """Metrics of one recorded run (``mode`` "regulation" or "pivoting").
    ``t_end``: end of the goal in the run's time (None: the last sample)."""
    m = manip_mask(cols, t_end)
    res: Dict = {"samples": int(m.sum())}
    if not m.any():
        res["manipulated"] = False
        return res
    res["manipulated"] = True
    t = cols["t"][m]
    res["manip_duration"] = float(t[-1] - t[0])
    err = {k: v[m] for k, v in errors(cols).items()}
    final = t >= t[-1] - FINAL_WINDOW
    for k, v in err.items():
        vv = v[final]
        vv = vv[np.isfinite(vv)]
        res["final_" + k] = float(abs(vv.mean())) if len(vv) else float("nan")
    if mode == "pivoting":
        res["final_task_f_c"] = float("nan")   # not controlled while pivoting
    res["final_k_s"] = float(np.mean(cols["k_s"][m][final]))
    res["final_gt_k_s"] = float(np.nanmean(cols["gt_k_s"][m][final]))
    gic = cols["gt_in_contact"][m]
    res["contact_kept"] = bool(np.all(gic[np.isfinite(gic)] > 0.5)) and bool(np.isfinite(gic).any())
    res["contact_lost_samples"] = int(np.sum(gic < 0.5))
    res["t_converge"] = convergence_time(t, err["task_x_c"], err["task_theta_c"])
    res["saturated_fraction"] = float(np.mean(cols["saturated"][m] > 0.5))
    if "force_guard" in cols:
        res["force_guard_fraction"] = float(np.mean(cols["force_guard"][m] > 0.5))
    faults = sorted({f for f in cols["fault"][m] if f})
    res["faults"] = faults
    return res


# ---------------------------------------------------------------------------
# Summary and table

METRIC_KEYS = ["final_est_x_c", "final_est_theta_c", "final_est_f_c",
               "final_task_x_c", "final_task_theta_c", "final_task_f_c"]


def summarize(runs: Iterable[Mapping]) -> Dict:
    """Per-experiment summary over its run records (each a dict with
    ``ok`` and ``metrics``).  Error statistics are over the runs that
    succeeded (ok); the others are counted with their reasons."""
    runs = list(runs)
    ok = [r for r in runs if r.get("ok")]
    s: Dict = {"runs": len(runs), "ok": len(ok),
               "failed": [(r.get("run"), r.get("failure")) for r in runs if not r.get("ok")]}
    for k in METRIC_KEYS + ["final_est_k_s", "final_k_s", "final_gt_k_s"]:
        vals = np.array([r["metrics"].get(k, np.nan) for r in ok], dtype=float)
        vals = vals[np.isfinite(vals)]
        s[k] = {"mean": float(vals.mean()) if len(vals) else None,
                "worst": float(vals.max()) if len(vals) else None, "n": int(len(vals))}
    tc = [r["metrics"].get("t_converge") for r in ok]
    conv = np.array([v for v in tc if v is not None], dtype=float)
    s["converged"] = int(len(conv))
    s["t_converge"] = {"mean": float(conv.mean()) if len(conv) else None,
                       "worst": float(conv.max()) if len(conv) else None}
    d = np.array([r.get("wall_time", np.nan) for r in runs], dtype=float)
    s["wall_time_mean"] = float(np.nanmean(d)) if np.isfinite(d).any() else None
    return s


def _fmt(stat: Optional[Mapping], scale: float = 1.0, digits: int = 3) -> str:
    if not stat or stat.get("mean") is None:
        return "—"
    return f"{stat['mean'] * scale:.{digits}g} / {stat['worst'] * scale:.{digits}g}"


def _fmt_conv(s: Mapping) -> str:
    n_ok = s["ok"]
    if n_ok == 0:
        return "—"
    tc = s["t_converge"]
    if tc["mean"] is None:
        return f"0/{n_ok}"
    return f"{s['converged']}/{n_ok}: {tc['mean']:.2f} / {tc['worst']:.2f}"


def markdown_table(rows: Sequence[tuple]) -> str:
    """rows: (label, summary, paper figure).  Errors are "mean / worst" over
    the successful runs."""
    head = ("| experiment | runs ok | estimate error x_c [mm] | theta_c [rad] | f_c [N] "
            "| task error x_c [mm] | theta_c [rad] | f_c [N] | converged: t mean / worst [s] "
            "| paper (estimate error, mean) |")
    sep = "|" + "---|" * 10
    lines = [head, sep]
    for label, s, paper in rows:
        lines.append("| " + " | ".join([
            label, f"{s['ok']}/{s['runs']}",
            _fmt(s["final_est_x_c"], 1e3), _fmt(s["final_est_theta_c"]), _fmt(s["final_est_f_c"]),
            _fmt(s["final_task_x_c"], 1e3), _fmt(s["final_task_theta_c"]), _fmt(s["final_task_f_c"]),
            _fmt_conv(s), paper]) + " |")
    return "\n".join(lines)


def stiffness_table(rows: Sequence[tuple]) -> str:
    lines = ["| experiment | k_s estimate, final (mean) [N m/rad] | true secant k_s (mean) | "
             "|k_s error| mean / worst |", "|---|---|---|---|"]
    for label, s, _paper in rows:
        ks, gks = s["final_k_s"], s["final_gt_k_s"]
        lines.append(f"| {label} | {ks['mean']:.3f} | {gks['mean']:.3f} | {_fmt(s['final_est_k_s'])} |"
                     if ks["mean"] is not None else f"| {label} | — | — | — |")
    return "\n".join(lines)
