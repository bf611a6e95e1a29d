#!/usr/bin/env python3
"""Is the filter's covariance honest?  Over the recorded runs of
scripts/run_experiments.py (its <out>/<experiment>/run_<k>.csv), after the
first --settle seconds of regulation or pivoting, per experiment:

- 1-sigma coverage of x_c, theta_c, f_c: the fraction of samples with
  |x_hat - x_true| <= sqrt(P_ii) (about 68 % for an honest covariance);
- NEES of [x_c, theta_c, f_c] with the diagonal of P (the runs record the
  variances only): the fraction of samples inside the two-sided 95 %
  chi-square(3) band [0.216, 9.35];
- NIS of the last update against chi-square(m), m = 3 measurement rows or 4
  with the height row (``--height EXP,...``): the fraction inside its band;

and the median of each ratio, so a reader sees which way it is off (a
median NEES far below 3 means the covariance is too large).

    .venv/bin/python scripts/consistency.py results [--settle 5] [--height a,b]

Successful runs only (summary.json's ok).  No model of the filter here:
numbers from the CSVs and the chi-square quantiles.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from experiments import analysis  # noqa: E402

# Two-sided 95 % chi-square quantiles (2.5 %, 97.5 %) by degrees of freedom.
CHI2_95 = {1: (0.000982, 5.024), 2: (0.0506, 7.378), 3: (0.2158, 9.348), 4: (0.4844, 11.143)}


def run_consistency(cols, settle: float, m: int) -> dict:
    mask = analysis.manip_mask(cols)
    if not mask.any():
        return {}
    t = cols["t"][mask]
    keep = t >= t[0] + settle
    e = np.stack([(cols[q] - cols["gt_" + q])[mask][keep] for q in analysis.QUANTITIES])
    var = np.stack([cols["var_" + q][mask][keep] for q in analysis.QUANTITIES])
    ok = np.all(np.isfinite(e), axis=0) & np.all(var > 0, axis=0)
    e, var = e[:, ok], var[:, ok]
    if e.shape[1] == 0:
        return {}
    nees = np.sum(e * e / var, axis=0)
    lo, hi = CHI2_95[3]
    nis = cols["nis"][mask][keep][ok]
    nis = nis[np.isfinite(nis) & (nis > 0)]
    nlo, nhi = CHI2_95[m]
    out = {"samples": int(e.shape[1]),
           "nees_in_band": float(np.mean((nees >= lo) & (nees <= hi))),
           "nees_median": float(np.median(nees))}
    for i, q in enumerate(analysis.QUANTITIES):
        out["cover_" + q] = float(np.mean(np.abs(e[i]) <= np.sqrt(var[i])))
    if len(nis):
        out["nis_in_band"] = float(np.mean((nis >= nlo) & (nis <= nhi)))
        out["nis_median"] = float(np.median(nis))
    return out


def table(results: Sequence[Path], settle: float = 5.0,
          height: Iterable[str] = ("regulation_default", "pivoting_default")) -> str:
    """The consistency table (markdown) over the runs of each output directory."""
    height = set(height)
    lines = [f"After the first {settle:g} s of each goal; successful runs; fractions of samples.", "",
             "| experiment | runs | 1-sigma coverage x_c / theta_c / f_c (honest: 0.68) "
             "| NEES(diag) in 95 % band (median; honest: 0.95, 2.4) | NIS in 95 % band (median) |",
             "|---|---|---|---|---|"]
    for res in results:
        summary = json.loads((res / "summary.json").read_text())
        for name in summary["summaries"]:
            m = 4 if name in height else 3
            rows = []
            for rec_path in sorted((res / name).glob("run_*.json")):
                r = json.loads(rec_path.read_text())
                csv = res / name / f"run_{r['run']}.csv"
                if r.get("ok") and csv.is_file():
                    c = run_consistency(analysis.read_csv(csv), settle, m)
                    if c:
                        rows.append(c)
            if not rows:
                continue

            def mean(k):
                v = [r[k] for r in rows if k in r]
                return float(np.mean(v)) if v else float("nan")
            cover = " / ".join(f"{mean('cover_' + q):.2f}" for q in analysis.QUANTITIES)
            lines.append(f"| {name} | {len(rows)} | {cover} | {mean('nees_in_band'):.2f} ({mean('nees_median'):.3g}) "
                         f"| {mean('nis_in_band'):.2f} ({mean('nis_median'):.3g}, {m} dof) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", type=Path, nargs="+", help="output directories of run_experiments.py")
    ap.add_argument("--settle", type=float, default=5.0, help="s after the approach left out (default 5)")
    ap.add_argument("--height", default="regulation_default,pivoting_default",
                    help="experiments whose filter has the height row (NIS with 4 dof)")
    args = ap.parse_args(argv)
    print(table(args.results, args.settle, (s.strip() for s in args.height.split(",") if s.strip())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
