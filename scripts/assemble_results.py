#!/usr/bin/env python3
"""docs/results.md from the reports of the runs that made it: the
experiment rows of each ``scripts/run_experiments.py`` output directory, in
the protocol's order, as those invocations printed them; the covariance's
consistency over the same runs (``scripts/consistency.py``); each
``scripts/run_robustness.py`` output's ``robustness.md``; notes written after
the run (a file of one's own, optional); then every invocation's own report,
unchanged.  Nothing is computed here but the consistency: every figure is the
runners'.

    .venv/bin/python scripts/assemble_results.py --experiments DIR [DIR ...] \\
        [--robustness DIR ...] [--notes FILE] [--figures PNG ...] [--out docs/results.md]
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import List, Sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))
import consistency  # noqa: E402
from experiments.protocol import EXPERIMENTS, REPO  # noqa: E402

HEADER_KEYS = ("Command:", "Date:", "Code:", "Machine:")


def demote(text: str, by: int) -> str:
    """Every markdown heading ``by`` levels deeper."""
    return re.sub(r"^(#+) ", lambda m: "#" * (len(m.group(1)) + by) + " ", text, flags=re.M)


def header_lines(report: str) -> List[str]:
    """The provenance lines (command, date, code, machine) of a report."""
    return [ln.rstrip() for ln in report.splitlines() if ln.startswith(HEADER_KEYS)]


def experiment_rows(report: str) -> tuple:
    """The experiment table of a run_experiments report: (header lines, rows)."""
    lines = report.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| experiment | runs ok"))
    head = lines[start:start + 2]
    rows = []
    for ln in lines[start + 2:]:
        if not ln.startswith("|"):
            break
        rows.append(ln)
    return head, rows


def label_order(row: str) -> int:
    """A row's place in the protocol's order (by its experiment's label)."""
    label = row.split("|")[1].strip()
    for i, e in enumerate(EXPERIMENTS.values()):
        if e.label == label:
            return i
    return len(EXPERIMENTS)


def assemble(experiments: Sequence[Path], robustness: Sequence[Path] = (), notes: str = "",
             figures: Sequence[Path] = ()) -> str:
    reports = [(d, (d / "results.md").read_text()) for d in experiments]
    head, rows = None, []
    for _, text in reports:
        h, r = experiment_rows(text)
        head = head or h
        rows += r
    rows.sort(key=label_order)
    out = ["# Results: the paper's protocol and the robustness table, in simulated time", "",
           "> Assembled by `scripts/assemble_results.py` from the reports of the runs",
           "> below, which printed every figure; the consistency is computed here from",
           "> those runs' recordings (`scripts/consistency.py`). Simulated time (headless,",
           "> or lock-step over DDS): the same seeds give the same numbers on any machine.", "",
           "## The runs", ""]
    for d, text in reports:
        out += [f"`{d}`:", ""] + [f"- {ln.rstrip(' ')}" for ln in header_lines(text)] + [""]
    for d in robustness:
        text = (d / "robustness.md").read_text()
        out += [f"`{d}` (robustness):", ""] + [f"- {ln.rstrip(' ')}" for ln in header_lines(text)] + [""]
    out += ["## The paper's experiments (mean / worst final error over the successful runs)", ""]
    out += list(head) + rows + [""]
    out += ["## Is the covariance honest?", "",
            "`scripts/consistency.py` over the same runs:", "",
            consistency.table(list(experiments)), ""]
    if robustness:
        out += ["## Robustness: the defaults with one change per row", ""]
        for d in robustness:
            out += [demote((d / "robustness.md").read_text().strip(), 2), ""]
    if figures:
        out += ["## Figures", ""]
        for f in figures:
            rel = Path(f).resolve().relative_to((REPO / "docs").resolve())
            out += [f"![{rel.stem}]({rel.as_posix()})", ""]
    if notes.strip():
        out += ["## Notes written after the run", "", notes.strip(), ""]
    out += ["## Each invocation's own report", ""]
    for d, text in reports:
        out += [f"### `{d}`", "", demote(text.strip(), 2), ""]
    return "\n".join(out).rstrip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--experiments", type=Path, nargs="+", required=True,
                    help="output directories of scripts/run_experiments.py")
    ap.add_argument("--robustness", type=Path, nargs="*", default=[],
                    help="output directories of scripts/run_robustness.py")
    ap.add_argument("--notes", type=Path, help="notes written after the run (markdown)")
    ap.add_argument("--figures", type=Path, nargs="*", default=[], help="figures under docs/ to show")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "results.md")
    args = ap.parse_args(argv)
    notes = args.notes.read_text() if args.notes else ""
    args.out.write_text(assemble(args.experiments, args.robustness, notes, args.figures))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
