#!/usr/bin/env bash
# The plant's and the closed loop's speed against the speed work's baseline, ad7e2a4 (landed main
# when that work began; it measured 11.5× real time for the plant bench and 21 s simulated in
# 3.4 s, 6.2×, for `host-sim push --after 20`), in interleaved rounds on this machine. Wall-clock
# rates on a shared VM move 2-4× from one minute to the next; the ratio of two runs next to each
# other moves much less, and times the issue's figure it gives the rate on the issue's own scale.
# Usage: tests/scripts/speed_vs_baseline.sh [ROUNDS]   (default 5; builds the baseline in a git
# worktree under target/baseline the first time, ~8 min, then ~1 min per round)
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-5}
base=ad7e2a4
wt=target/baseline
[ -d "$wt" ] || git worktree add --detach "$wt" "$base" >/dev/null
(cd "$wt" && cargo build -q --release -p host-sim --bench realtime --bin host-sim)
cargo build -q --release -p host-sim --bench realtime --bin host-sim
bench() { ls -t "$1"/target/release/deps/realtime-* | grep -v '\.d$' | head -1; }
base_bench=$(bench "$wt")
now_bench=$(bench .)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# Milliseconds of wall time of a command.
wall() { local t0; t0=$(date +%s%N); "$@" >/dev/null; echo $((($(date +%s%N) - t0) / 1000000)); }
sim=21 # push --after 20: 1 s before the push, 20 after
for i in $(seq "$rounds"); do
  b=$("$base_bench" | awk '/best real-time factor/ {sub("×", "", $4); print $4}')
  now=$("$now_bench")
  r=$(echo "$now" | awk '/best real-time factor, reference/ {sub("×", "", $6); print $6}')
  f=$(echo "$now" | awk '/best real-time factor, fast/ {sub("×", "", $6); print $6}')
  pb=$(wall "$wt"/target/release/host-sim push --after 20 --out "$out/b")
  pr=$(wall target/release/host-sim push --after 20 --out "$out/r")
  pf=$(wall target/release/host-sim push --after 20 --fast-plant --out "$out/f")
  echo "$i $b $r $f $pb $pr $pf"
done | python3 -c '
import statistics, sys
sim = 21
rows = []
for line in sys.stdin:
    i, b, r, f, pb, pr, pf = line.split()
    b, r, f = float(b), float(r), float(f)
    pb, pr, pf = (1000 * sim / float(x) for x in (pb, pr, pf))
    print(f"round {i}: plant bench {b:.1f}x (ad7e2a4), {r:.1f}x (reference), {f:.1f}x (fast); "
          f"push --after 20 in all {pb:.1f}x, {pr:.1f}x, {pf:.1f}x", flush=True)
    rows.append((b, r, f, pb, pr, pf))
cols = list(zip(*rows))
def span(name, xs):
    print(f"{name:<52} {min(xs):6.2f}-{max(xs):.2f} (median {statistics.median(xs):.2f})")
for what, k, scale, goal in (("plant bench", 0, 11.5, 20), ("push --after 20 in all", 3, 6.2, 10)):
    base, ref, fast = cols[k], cols[k + 1], cols[k + 2]
    print()
    span(f"{what}, ad7e2a4 (x real time, this machine now)", base)
    span(f"{what}, reference kernel", ref)
    span(f"{what}, fast kernel", fast)
    span("  reference / ad7e2a4, per round", [a / b for a, b in zip(ref, base)])
    span("  fast / ad7e2a4, per round", [a / b for a, b in zip(fast, base)])
    # Noise only ever slows a run: the best of the rounds is each build at its own speed.
    r, f = max(ref) / max(base), max(fast) / max(base)
    print(f"  best of the rounds: reference x{r:.2f}, fast x{f:.2f} ad7e2a4; on the issue scale "
          f"({scale}x at ad7e2a4; goal >= {goal}x): {scale * r:.1f}x and {scale * f:.1f}x")
'
