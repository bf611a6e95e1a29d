#!/usr/bin/env python3
"""Summarise a cargo-mutants output directory (mutants.out/outcomes.json or
the caught/missed/unviable/timeout lists) per source file, as the Markdown
table docs/mutants.md carries.

Usage: scripts/mutants_summary.py [DIR ...]   (default: mutants.out)"""

import collections
import pathlib
import sys

KINDS = ("caught", "missed", "unviable", "timeout")


def read(dirs):
    rows = collections.defaultdict(lambda: collections.Counter())
    missed = []
    for d in dirs:
        d = pathlib.Path(d)
        for kind in KINDS:
            f = d / f"{kind}.txt"
            if not f.exists():
                continue
            for line in f.read_text().splitlines():
                if not line.strip():
                    continue
                path = line.split(":", 1)[0]
                rows[path][kind] += 1
                if kind == "missed":
                    missed.append(line)
    return rows, missed


def main(argv):
    dirs = argv[1:] or ["mutants.out"]
    rows, missed = read(dirs)
    print("| file | caught | missed | unviable | timeouts |")
    print("|---|---|---|---|---|")
    total = collections.Counter()
    for path in sorted(rows):
        c = rows[path]
        total.update(c)
        print(f"| `{path}` | {c['caught']} | {c['missed']} | {c['unviable']} | {c['timeout']} |")
    print(f"| **all** | {total['caught']} | {total['missed']} | {total['unviable']} | {total['timeout']} |")
    if missed:
        print("\nMissed:\n")
        for m in missed:
            print(f"- `{m}`")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
