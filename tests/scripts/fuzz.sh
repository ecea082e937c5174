#!/bin/sh
# Runs one coverage-guided fuzz target (cargo-fuzz, libFuzzer; nightly Rust) for SECONDS:
#   tests/scripts/fuzz.sh TARGET SECONDS [libFuzzer options...]
# Targets: link_decoder pil_server planner qp urdf plant_config campaign_spec (fuzz/Cargo.toml).
# Reads the checked-in seeds in fuzz/corpus/TARGET and keeps what it finds in
# target/fuzz-corpus/TARGET (not checked in); a crash leaves its input in fuzz/artifacts/TARGET
# and fails. Prints "TARGET: N executions in S s". Needs `cargo install cargo-fuzz --locked`
# and the nightly toolchain below (`rustup toolchain install nightly-2026-05-19 --profile
# minimal`; FUZZ_TOOLCHAIN picks another).
set -eu
target=$1
seconds=$2
shift 2
root=$(cd "$(dirname "$0")/../.." && pwd)
work="$root/target/fuzz-corpus/$target"
mkdir -p "$work"
log="$root/target/fuzz-$target.log"
cd "$root/fuzz"
status=0
toolchain=${FUZZ_TOOLCHAIN:-nightly-2026-05-19}
cargo "+$toolchain" fuzz run "$target" "$work" "corpus/$target" -- \
    -max_total_time="$seconds" -print_final_stats=1 "$@" >"$log" 2>&1 || status=$?
runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
if [ "$status" -ne 0 ]; then
    tail -n 60 "$log"
    echo "$target: FAILED after ${runs:-?} executions (log: $log)"
    exit "$status"
fi
echo "$target: ${runs:-?} executions in $seconds s"
