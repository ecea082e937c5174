#!/usr/bin/env bash
# Instructions per 20 kHz plant step and per simulated second of the closed loop (valgrind
# callgrind): the speed figures that repeat on a noisy machine. Each is the difference of a long
# and a short run, so start-up (URDF parsing, tables) cancels.
# Usage: tests/scripts/sim_icount.sh   (needs valgrind; about 25 min; both plant kernels)
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build -q --release -p host-sim --bench realtime --bench closed_loop
bench() { ls -t target/release/deps/"$1"-* | grep -v '\.d$' | head -1; }
count() { valgrind --tool=callgrind --callgrind-out-file=/dev/null "$@" 2>&1 | awk '/Collected/ {print $4}'; }
# delta "VARS" "VARS" CMD: instructions of CMD with the second environment minus the first.
delta() { echo $(( $( (export $2; count "${@:3}") ) - $( (export $1; count "${@:3}") ) )); }
plant=$(bench realtime)
for kernel in reference fast; do
  for hz in 20000 10000; do
    # 0.1 s more simulated in the second run.
    d=$(delta "REALTIME_KERNEL=$kernel REALTIME_HZ=$hz REALTIME_SECONDS=0.1 REALTIME_REPEATS=1" \
      "REALTIME_KERNEL=$kernel REALTIME_HZ=$hz REALTIME_SECONDS=0.2 REALTIME_REPEATS=1" "$plant")
    echo "plant at $(( hz / 1000 )) kHz, $kernel kernel: $(( d * 10 / hz )) instructions per step (PD stand, 8 contacts, 15 actuators), $(( d / 100000 )) M per simulated second"
  done
done
loop=$(bench closed_loop)
for kernel in reference fast; do
  for hz in 20000 10000; do
    # 1 s more simulated in the second run (the demo push, 1.5 s to 2.5 s).
    d=$(delta "CLOSED_LOOP_KERNEL=$kernel CLOSED_LOOP_HZ=$hz CLOSED_LOOP_AFTER=0.5 CLOSED_LOOP_REPEATS=1" \
      "CLOSED_LOOP_KERNEL=$kernel CLOSED_LOOP_HZ=$hz CLOSED_LOOP_AFTER=1.5 CLOSED_LOOP_REPEATS=1" "$loop")
    echo "closed loop at $(( hz / 1000 )) kHz, $kernel kernel: $(( d / 1000000 )) M instructions per simulated second"
  done
done
# The whole `host-sim push` (the demo push, 6 s simulated, outputs included; every thread's
# instructions: the outputs run beside each other, off the closed loop's path).
cargo build -q --release -p host-sim --bin host-sim
out=$(mktemp -d)
for flag in "" --fast-plant; do
  for hz in 20000 10000; do
    n=$(count target/release/host-sim push --physics-hz "$hz" $flag --out "$out/$hz")
    echo "host-sim push --physics-hz $hz $flag (6 s with outputs): $(( n / 1000000 )) M instructions"
  done
done
rm -rf "$out"
