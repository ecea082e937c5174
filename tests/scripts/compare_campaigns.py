#!/usr/bin/env python3
"""Compares two runs of the same campaign run for run (e.g. `--engine native` and `--engine mujoco`).

Usage: tests/scripts/compare_campaigns.py A B [--labels NAME_A NAME_B]
A and B are `host-sim campaign` output folders (their runs.jsonl) of the same spec and seed: every
run must have the same sampled values in both (checked). Prints, as markdown: the runs recovered in
both, in one only and in neither, overall, by steps taken and by heading sector (of the push's
heading, 8 × 45°, as the campaign summary's sectors); the mean of each outcome figure over the runs
both recovered; and the runs whose outcomes differ, with their push. Standard library only.
"""
import json
import math
import sys

SECTORS = ["forward", "forward-left", "left", "back-left", "backward", "back-right", "right",
           "forward-right"]


def load(folder):
    runs = {}
    with open(f"{folder}/runs.jsonl") as f:
        for line in f:
            r = json.loads(line)
            p = r["params"]
            # runs.jsonl before the one Push type (893dc12) said `torso_push` for `point`.
            if "torso_push" in p:
                p["point"] = "torso" if p.pop("torso_push") else "pelvis"
            runs[r["run"]] = r
    return runs


def sector(heading_deg):
    return SECTORS[int(math.floor(((heading_deg + 22.5) % 360.0) / 45.0)) % 8]


def steps_class(steps):
    return "no step" if steps == 0 else "1 step" if steps == 1 else "2 steps" if steps == 2 else "3+ steps"


def wilson(k, n, z=1.96):
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def rate(k, n):
    lo, hi = wilson(k, n)
    return f"{k}/{n}, {100 * k / n:.1f} % ({100 * lo:.1f}-{100 * hi:.1f} %)" if n else "—"


def main():
    args = sys.argv[1:]
    labels = ["A", "B"]
    if "--labels" in args:
        i = args.index("--labels")
        labels = args[i + 1:i + 3]
        del args[i:i + 3]
    if len(args) != 2 or len(labels) != 2:
        sys.exit(__doc__)
    a, b = load(args[0]), load(args[1])
    if a.keys() != b.keys():
        sys.exit(f"the campaigns have different runs ({len(a)} and {len(b)})")
    for k in a:
        if a[k]["params"] != b[k]["params"]:
            sys.exit(f"run {k} was sampled differently: not the same spec and seed")
    la, lb = labels
    print(f"| runs | total | {la} recovered | {lb} recovered | both | {la} only | {lb} only | neither |")
    print("|---|---:|---|---|---:|---:|---:|---:|")

    def row(name, keys):
        keys = list(keys)
        ra = [k for k in keys if a[k]["outcome"]["recovered"]]
        rb = [k for k in keys if b[k]["outcome"]["recovered"]]
        both = len(set(ra) & set(rb))
        print(f"| {name} | {len(keys)} | {rate(len(ra), len(keys))} | {rate(len(rb), len(keys))} | "
              f"{both} | {len(ra) - both} | {len(rb) - both} | {len(keys) - len(set(ra) | set(rb))} |")

    row("all", a)
    for c in ["no step", "1 step", "2 steps", "3+ steps"]:
        keys = [k for k in a if steps_class(a[k]["outcome"]["steps"]) == c]
        if keys:
            row(f"{c} (on {la})", keys)
    stepped = [k for k in a if a[k]["outcome"]["steps"] > 0 or b[k]["outcome"]["steps"] > 0]
    row("stepped on either", stepped)
    for s in SECTORS:
        row(f"{s}, stepped on either",
            [k for k in stepped if sector(a[k]["params"]["heading_deg"]) == s])
    print()
    both = [k for k in a if a[k]["outcome"]["recovered"] and b[k]["outcome"]["recovered"]]
    print(f"Over the {len(both)} runs both recovered (mean {la} / {lb}):")
    print()
    for key in ["steps", "max_com_speed_mps", "min_pelvis_height_m", "max_pelvis_tilt_rad",
                "max_foot_slip_m"]:
        ma = sum(a[k]["outcome"][key] for k in both) / max(1, len(both))
        mb = sum(b[k]["outcome"][key] for k in both) / max(1, len(both))
        print(f"- {key}: {ma:.4f} / {mb:.4f}")
    same_steps = sum(a[k]["outcome"]["steps"] == b[k]["outcome"]["steps"] for k in both)
    print(f"- the same number of steps in {same_steps} of them")
    for key in ["nan_commands", "out_of_range_commands", "valve_isolations_while_up"]:
        print(f"- {key} (all runs): {sum(a[k]['outcome'][key] for k in a)} / "
              f"{sum(b[k]['outcome'][key] for k in b)}")
    print(f"- panicked (all runs): {sum(bool(a[k]['outcome']['panicked']) for k in a)} / "
          f"{sum(bool(b[k]['outcome']['panicked']) for k in b)}")
    differ = [k for k in a if a[k]["outcome"]["recovered"] != b[k]["outcome"]["recovered"]]
    print()
    print(f"Runs recovered on one engine only ({len(differ)}):")
    print()
    print(f"| run | impulse (N·s) | heading (°) | sector | duration (s) | {la} | {lb} |")
    print("|---:|---:|---:|---|---:|---|---|")
    for k in sorted(differ):
        p = a[k]["params"]

        def out(r):
            o = r[k]["outcome"]
            return f"{'recovered' if o['recovered'] else 'fell'}, {o['steps']} step(s)"
        print(f"| {k} | {p['impulse_ns']:.1f} | {p['heading_deg']:.0f} | {sector(p['heading_deg'])} | "
              f"{p['duration_s']:.2f} | {out(a)} | {out(b)} |")


if __name__ == "__main__":
    main()
