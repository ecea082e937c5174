#!/usr/bin/env python3
"""Where a push campaign's failures come from: standing against stepping, by impulse and heading,
and for every failed run that stepped, how its first step landed.

Usage: step_failures.py SPEC OUT [HOST_SIM]

OUT is the `--out` folder of `host-sim campaign SPEC` (its runs.jsonl). Each failed run that took
a step is re-run alone (`host-sim campaign SPEC --only-run K --out OUT/failed/run-K`, two at a
time) and its run.csv read at the first touchdown (the first tick that leaves SWING): the swing's
length, how far the swing foot came down along the step from the last planned footstep (negative:
short), and the capture point beyond the landed foot along the step (positive: not caught).
HOST_SIM defaults to target/release/host-sim. Standard library only.
"""
import csv
import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor


def rate(runs):
    return f"{sum(r['outcome']['recovered'] for r in runs)} of {len(runs)}"


def landing(out_dir):
    with open(os.path.join(out_dir, "run.csv")) as f:
        rows = list(csv.reader(f))
    ix = {h.split(" ")[0]: i for i, h in enumerate(rows[0])}
    d = [[float(v) for v in r] for r in rows[1:]]
    col = lambda r, n: r[ix[n]]
    start = next((k for k, r in enumerate(d) if col(r, "phase") == 3), None)
    if start is None:
        return None
    touch = next((k for k in range(start, len(d)) if col(d[k], "phase") != 3), None)
    if touch is None:
        return None
    before, at = d[touch - 1], d[touch]
    moved = [
        abs(col(at, f"foot_{s}_x") - col(d[start], f"foot_{s}_x"))
        + abs(col(at, f"foot_{s}_y") - col(d[start], f"foot_{s}_y"))
        for s in ("left", "right")
    ]
    sw, st = ("left", "right") if moved[0] > moved[1] else ("right", "left")
    target = (col(before, "footstep_x"), col(before, "footstep_y"))
    stance = (col(at, f"foot_{st}_x"), col(at, f"foot_{st}_y"))
    foot = (col(at, f"foot_{sw}_x"), col(at, f"foot_{sw}_y"))
    cp = (col(at, "capture_x"), col(at, "capture_y"))
    step = (target[0] - stance[0], target[1] - stance[1])
    length = math.hypot(*step)
    u = (step[0] / length, step[1] / length)
    along = lambda p, q: (p[0] - q[0]) * u[0] + (p[1] - q[1]) * u[1]
    return {
        "swing_s": at[0] - d[start][0],
        "short_m": along(foot, target),
        "capture_beyond_m": along(cp, foot),
    }


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    spec, out = sys.argv[1], sys.argv[2]
    host_sim = sys.argv[3] if len(sys.argv) > 3 else "target/release/host-sim"
    with open(os.path.join(out, "runs.jsonl")) as f:
        runs = [json.loads(line) for line in f]
    stood = [r for r in runs if r["outcome"]["steps"] == 0]
    stepped = [r for r in runs if r["outcome"]["steps"] > 0]
    imp = lambda r: r["params"]["impulse_ns"]
    print(f"{len(runs)} runs: without a step {rate(stood)} recovered, with a step {rate(stepped)}")
    edges = sorted({5 * math.floor(imp(r) / 5) for r in runs})
    for lo in edges:
        a = [r for r in stood if lo <= imp(r) < lo + 5]
        b = [r for r in stepped if lo <= imp(r) < lo + 5]
        print(f"  {lo}-{lo + 5} N·s: without a step {rate(a)}, with a step {rate(b)}")
    big = [r for r in runs if imp(r) > 20]
    head = lambda r: abs(r["params"]["heading_deg"])
    for name, lo, hi in [
        ("from behind (heading within 45°)", 0, 45),
        ("sideways (67.5-112.5° either way)", 67.5, 112.5),
        ("from the front (135-180° either way)", 135, 181),
    ]:
        print(f"  above 20 N·s, {name}: {rate([r for r in big if lo <= head(r) < hi])}")
    failed = [r["run"] for r in stepped if not r["outcome"]["recovered"]]

    def rerun(k):
        d = os.path.join(out, "failed", f"run-{k}")
        subprocess.run(
            [host_sim, "campaign", spec, "--only-run", str(k), "--out", d],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        return k, landing(d)

    with ThreadPoolExecutor(2) as pool:
        found = [(k, l) for k, l in pool.map(rerun, failed) if l]
    print(f"{len(failed)} failed runs that stepped; their first touchdown:")
    print("   run  swing (s)  landed along the step from the footstep (m)  capture point beyond it (m)")
    for k, l in found:
        print(f"  {k:4d}  {l['swing_s']:9.3f}  {l['short_m']:+44.3f}  {l['capture_beyond_m']:+27.3f}")
    short = [l for _, l in found if l["short_m"] < -0.1]
    if short:
        print(
            f"{len(short)} of them landed more than 10 cm short: swing "
            f"{min(l['swing_s'] for l in short):.3f}-{max(l['swing_s'] for l in short):.3f} s, "
            f"{-max(l['short_m'] for l in short) * 100:.0f}-{-min(l['short_m'] for l in short) * 100:.0f} cm "
            f"short, capture point up to {max(l['capture_beyond_m'] for l in short) * 100:.0f} cm beyond the foot"
        )


if __name__ == "__main__":
    main()
