#!/usr/bin/env python3
"""Summarise a cargo-mutants output directory (mutants.out/outcomes.json or
the caught/missed/unviable/timeout lists) per source file, as the Markdown
table docs/mutants.md carries. A missed mutant is a documented equivalent
when scripts/mutants_equivalents.txt names it (file and description, without
line and column; at most the count given there); the rest are listed as
missed outside the equivalents, and the exit status is 1 if there are any.

A later DIR supersedes the earlier ones for every function it has mutants
of, so the groups' runs followed by re-runs of some functions on newer code
give the table of that code.

Usage: scripts/mutants_summary.py [DIR ...]   (default: mutants.out)"""

import collections
import pathlib
import sys

KINDS = ("caught", "missed", "unviable", "timeout")
EQUIVALENTS = pathlib.Path(__file__).with_name("mutants_equivalents.txt")


def equivalents(path=EQUIVALENTS):
    """{"file: description": (count, why)}"""
    out = {}
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        count, name, why = (f.strip() for f in line.split(" | ", 2))
        out[name] = (int(count), why)
    return out


def name_of(line):
    """`core/src/x.rs:12:5: replace ...` -> `core/src/x.rs: replace ...`"""
    path, rest = line.split(":", 1)
    parts = rest.split(":", 2)
    if len(parts) == 3 and parts[0].isdigit() and parts[1].isdigit():
        rest = parts[2]
    return f"{path}:{rest}"


def classify(missed, known):
    """(documented equivalents, the others) of the missed mutants."""
    used = collections.Counter()
    documented, others = [], []
    for m in missed:
        n = name_of(m)
        if n in known and used[n] < known[n][0]:
            used[n] += 1
            documented.append(m)
        else:
            others.append(m)
    return documented, others


def function_of(line):
    """(file, function) a mutant is in: `... in FUNC` or `replace FUNC -> T with V`
    / `replace FUNC with V`."""
    path = line.split(":", 1)[0]
    desc = name_of(line).split(": ", 1)[1]
    if " in " in desc:
        return path, desc.rsplit(" in ", 1)[1]
    rest = desc[len("replace "):] if desc.startswith("replace ") else desc
    return path, rest.split(" -> ", 1)[0].split(" with ", 1)[0]


def outcomes(d):
    """[(kind, line)] of one cargo-mutants output directory."""
    d = pathlib.Path(d)
    out = []
    for kind in KINDS:
        f = d / f"{kind}.txt"
        if f.exists():
            out += [(kind, line) for line in f.read_text().splitlines() if line.strip()]
    return out


def read(dirs):
    """Per file, the count of each outcome; and the missed. A later directory
    supersedes the earlier ones for every function it has mutants of (a
    re-run of some functions on newer code replaces their earlier results)."""
    kept = []
    for d in dirs:
        new = outcomes(d)
        covered = {function_of(line) for _, line in new}
        kept = [(k, line) for k, line in kept if function_of(line) not in covered] + new
    rows = collections.defaultdict(lambda: collections.Counter())
    missed = []
    for kind, line in kept:
        rows[line.split(":", 1)[0]][kind] += 1
        if kind == "missed":
            missed.append(line)
    return rows, missed


def main(argv):
    dirs = argv[1:] or ["mutants.out"]
    rows, missed = read(dirs)
    documented, others = classify(missed, equivalents())
    equiv = collections.Counter(m.split(":", 1)[0] for m in documented)
    print("| file | caught | missed | of them documented equivalents | unviable | timeouts |")
    print("|---|---|---|---|---|---|")
    total = collections.Counter()
    for path in sorted(rows):
        c = rows[path]
        total.update(c)
        print(f"| `{path}` | {c['caught']} | {c['missed']} | {equiv[path]} | {c['unviable']} | {c['timeout']} |")
    print(f"| **all** | {total['caught']} | {total['missed']} | {len(documented)} | {total['unviable']} | {total['timeout']} |")
    if documented:
        print("\nMissed, documented equivalents (scripts/mutants_equivalents.txt):\n")
        for m in documented:
            print(f"- `{m}`")
    print(f"\nMissed outside the documented equivalents: {len(others)}")
    for m in others:
        print(f"- `{m}`")
    return 1 if others else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
