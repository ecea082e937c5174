#!/usr/bin/env python3
"""Feeds the exported PR-MPC benchmark QPs to PyPI's daqp and quadprog and records their times.

Usage: bench_external.py QPS.json OUT.json [repeats]

QPS.json comes from `cargo run --release -p verification --bin bench-set -- export QPS.json`
(per-axis QPs: minimise 0.5 z'Hz + f'z s.t. A z <= b). For every QP and solver this records the
best of `repeats` solve times, the iteration count, the exit status and the max deviation from the
tight reference solution stored in the export. DAQP's time is the `solve_time` it reports itself
(setup, including its factorisation of H, excluded: the per-tick cost). quadprog reports no time, so
its time is the wall time of the call (it refactorises H on every call; Python call overhead of
about a microsecond is included).
"""
import json
import sys
import time

import numpy as np


def main():
    if len(sys.argv) < 3:
        print(__doc__)
        sys.exit(2)
    src, dst = sys.argv[1], sys.argv[2]
    repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 20
    doc = json.load(open(src))
    H = np.array(doc["H"], dtype=float)
    out = {"daqp": [], "quadprog": [], "versions": {}}
    import daqp
    import quadprog
    from importlib.metadata import version
    out["versions"] = {"daqp": version("daqp"), "quadprog": version("quadprog"), "numpy": np.__version__}
    for qp in doc["qps"]:
        f = np.array(qp["f"], dtype=float)
        A = np.array(qp["A"], dtype=float)
        b = np.array(qp["b"], dtype=float)
        ref = np.array(qp["reference"], dtype=float)
        blower = np.full(b.shape, -1e30)
        best, iters, flag, dev = float("inf"), 0, 0, 0.0
        for _ in range(repeats):
            x, _fval, exitflag, info = daqp.solve(H, f, A, b, blower)
            best = min(best, info["solve_time"])
            iters, flag = int(info["iterations"]), int(exitflag)
            dev = float(np.max(np.abs(np.asarray(x) - ref)))
        out["daqp"].append({"instance": qp["instance"], "axis": qp["axis"], "time_s": best,
                            "iterations": iters, "ok": flag == 1, "deviation": dev})
        best, dev, ok, iters = float("inf"), 0.0, True, 0
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                sol = quadprog.solve_qp(H, -f, -A.T, -b, 0)
                ok = True
            except ValueError:
                sol, ok = None, False
            best = min(best, time.perf_counter() - t0)
            if sol is not None:
                dev = float(np.max(np.abs(sol[0] - ref)))
                iters = int(sol[3][0])
        out["quadprog"].append({"instance": qp["instance"], "axis": qp["axis"], "time_s": best,
                                "iterations": iters, "ok": ok, "deviation": dev})
    json.dump(out, open(dst, "w"))
    for name in ("daqp", "quadprog"):
        per_instance = {}
        for r in out[name]:
            per_instance[r["instance"]] = per_instance.get(r["instance"], 0.0) + r["time_s"]
        t = np.array(sorted(per_instance.values())) * 1e6
        print(f"{name}: median {np.median(t):.2f} us, p99 {np.percentile(t, 99):.2f} us per instance "
              f"(both axes); max deviation {max(r['deviation'] for r in out[name]):.2e}; "
              f"failures {sum(not r['ok'] for r in out[name])}")


if __name__ == "__main__":
    main()
