#!/usr/bin/env python3
"""Runs a push campaign's shards as Ray tasks and merges them.

Each task runs `host-sim campaign SPEC --shard K/N` on a Ray worker and returns the slice's
files; the driver writes them under OUT/shards/K and runs `host-sim campaign merge`, which checks
that the slices are of one campaign and cover it, and writes the same summary.json and runs.jsonl
one process would (byte for byte).

  # a local Ray cluster on this machine (started and stopped by the script), 2 workers:
  python3 tests/scripts/ray_campaign.py tests/campaigns/default.toml --shards 16 --workers 2
  # an existing cluster (`ray start --head` on one machine, `ray start --address=HEAD:6379` on
  # the others; every node needs the same host-sim binary at --host-sim):
  python3 tests/scripts/ray_campaign.py tests/campaigns/default.toml --shards 64 --address auto

Requirements: tests/scripts/requirements-ray.txt (pinned), a release build of host-sim.
"""
import argparse
import os
import subprocess
import sys
import tempfile

import ray

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SLICE_FILES = ("campaign.json", "runs.jsonl")


@ray.remote
def run_shard(host_sim, spec_rel, spec_text, k, n, threads, extra):
    """One slice on this worker, in a scratch folder that holds the spec at its relative path
    (so every slice records the same spec path); returns the slice's files as text."""
    with tempfile.TemporaryDirectory(prefix="ray_campaign.") as tmp:
        spec = os.path.join(tmp, spec_rel)
        os.makedirs(os.path.dirname(spec) or tmp, exist_ok=True)
        with open(spec, "w") as f:
            f.write(spec_text)
        out = os.path.join(tmp, "out")
        cmd = [host_sim, "campaign", spec_rel, "--shard", f"{k}/{n}", "--threads", str(threads),
               "--out", out, *extra]
        run = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"shard {k}/{n} failed: {' '.join(cmd)}\n{run.stderr}")
        files = {}
        for name in SLICE_FILES:
            with open(os.path.join(out, name)) as f:
                files[name] = f.read()
        return k, files


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("spec", help="campaign spec (TOML), a path relative to the repository root")
    ap.add_argument("--shards", type=int, default=8, help="slices (Ray tasks)")
    ap.add_argument("--workers", type=int, default=2,
                    help="CPUs of the local cluster started when --address is not given")
    ap.add_argument("--address", default=None,
                    help="an existing Ray cluster (`auto`, or HOST:PORT); default: start a local one")
    ap.add_argument("--threads", type=int, default=1, help="host-sim threads (and Ray CPUs) per task")
    ap.add_argument("--host-sim", default=os.path.join(ROOT, "target/release/host-sim"))
    ap.add_argument("--runs", type=int, help="override the spec's run count")
    ap.add_argument("--seed", type=int, help="override the spec's seed")
    ap.add_argument("--out", default="out/campaign-ray")
    a = ap.parse_args()
    if a.shards < 1:
        sys.exit("--shards must be at least 1")
    spec_rel = os.path.relpath(os.path.abspath(a.spec), ROOT)
    with open(os.path.join(ROOT, spec_rel)) as f:
        spec_text = f.read()
    extra = []
    if a.runs is not None:
        extra += ["--runs", str(a.runs)]
    if a.seed is not None:
        extra += ["--seed", str(a.seed)]
    if a.address:
        ray.init(address=a.address)
    else:
        ray.init(num_cpus=a.workers, include_dashboard=False)
    print(f"ray: {ray.cluster_resources().get('CPU', 0):.0f} CPUs; {a.shards} shards of {spec_rel}",
          flush=True)
    host_sim = os.path.abspath(a.host_sim)
    task = run_shard.options(num_cpus=a.threads)
    pending = [task.remote(host_sim, spec_rel, spec_text, k, a.shards, a.threads, extra)
               for k in range(a.shards)]
    out = os.path.abspath(a.out)
    dirs = []
    done = 0
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        k, files = ray.get(ready[0])
        d = os.path.join(out, "shards", str(k))
        os.makedirs(d, exist_ok=True)
        for name, text in files.items():
            with open(os.path.join(d, name), "w") as f:
                f.write(text)
        dirs.append(d)
        done += 1
        print(f"  shard {k} done ({done}/{a.shards})", flush=True)
    ray.shutdown()
    dirs.sort(key=lambda d: int(os.path.basename(d)))
    merge = subprocess.run([host_sim, "campaign", "merge", *dirs, "--out", out], cwd=ROOT)
    sys.exit(merge.returncode)


if __name__ == "__main__":
    main()
