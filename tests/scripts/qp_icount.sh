#!/usr/bin/env bash
# Instruction counts per QP solve (valgrind callgrind): repeatable on a noisy machine.
# Usage: tests/scripts/qp_icount.sh   (prints a Markdown table; needs valgrind)
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build -q --release -p verification --bin qp-icount
bin=target/release/qp-icount
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "| solver path | start | solves | instructions median | p99 | max | iterations |"
echo "|---|---|---|---|---|---|---|"
for form in capture-f64 capture-f32 paper-f64; do
  for start in cold warm; do
    rm -f "$out"/cg.*
    iters=$(valgrind --tool=callgrind --callgrind-out-file="$out/cg.%p" --collect-atstart=no \
      --toggle-collect='qp_icount::solve_one' --dump-after='qp_icount::solve_one' \
      "$bin" "$form" "$start" 2>/dev/null | sed -E 's/.*iterations (.*)/\1/')
    cat "$out"/cg.* | awk '/^totals:/ && $2 > 0 {print $2}' | sort -n | awk -v f="$form" -v s="$start" -v it="$iters" \
      '{a[++n]=$1} END {printf "| %s | %s | %d | %d | %d | %d | %s |\n", f, s, n, a[int((n+1)/2)], a[int(n*0.99)], a[n], it}'
  done
done
