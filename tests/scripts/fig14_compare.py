#!/usr/bin/env python3
"""Compares two `host-sim sweep fig14` grids cell by cell (e.g. 20 kHz against --physics-hz 10000).

Usage: tests/scripts/fig14_compare.py A/fig14.csv B/fig14.csv
Prints the cells whose recovered counts agree, the recovered runs of each, the runs that differ
(sum over cells of |recovered A - recovered B|) and the cells that differ most.
"""
import csv
import sys


def load(path):
    cells = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            # Sweeps before the duration axis were all 0.1 s pushes.
            key = (r["mode"], r["direction"], float(r.get("duration_s", 0.1)), int(float(r["impulse_ns"])))
            cells[key] = (int(r["recovered"]), int(r["trials"]))
    return cells


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = load(sys.argv[1]), load(sys.argv[2])
    if a.keys() != b.keys():
        sys.exit("the two sweeps do not have the same grid")
    same = sum(a[k][0] == b[k][0] for k in a)
    runs = sum(t for _, t in a.values())
    rec_a = sum(r for r, _ in a.values())
    rec_b = sum(r for r, _ in b.values())
    differ = sum(abs(a[k][0] - b[k][0]) for k in a)
    print(f"cells {len(a)}, same recovered count in {same}; runs {runs} each")
    print(f"recovered: {rec_a} (A), {rec_b} (B), {100.0 * (rec_b - rec_a) / rec_a:+.1f} %")
    print(f"runs that differ (sum of |A - B| per cell): {differ} ({100.0 * differ / runs:.1f} % of runs)")
    worst = sorted((k for k in a if a[k][0] != b[k][0]), key=lambda k: -abs(a[k][0] - b[k][0]))
    for k in worst[:10]:
        print(f"  {k[0]}, {k[1]}, {k[2]} s, {k[3]} N·s: {a[k][0]} / {b[k][0]} of {a[k][1]}")


if __name__ == "__main__":
    main()
