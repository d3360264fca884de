#!/usr/bin/env bash
# Fuzzes every asset loader with cargo-fuzz (libFuzzer; needs a nightly toolchain and
# `cargo install cargo-fuzz`), seeded with the shipped assets. Usage:
#   fuzz/run.sh [seconds per target, default 60]
# Crashes land in fuzz/artifacts/<target>/ and make the script fail.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
# Same dependency versions as the crate; a build directory of its own (nightly flags).
cp Cargo.lock fuzz/Cargo.lock
export CARGO_TARGET_DIR="${FUZZ_TARGET_DIR:-$HOME/.cache/gaitreach/fuzz-target}"
corpus=fuzz/corpus
mkdir -p $corpus/{gaits,calibration,value_json,value_bin,grid_file}
cp assets/gaits.json $corpus/gaits/
cp assets/calibration.json $corpus/calibration/
cp assets/value.json $corpus/value_json/
cp assets/value.bin $corpus/value_bin/
cp reports/grid/beta0.0960_T0.50.grid $corpus/grid_file/
# No sanitizer: the loaders are safe Rust, and what is fuzzed for is panics (libFuzzer
# reports a panic as a crash); this also keeps the build affordable on 2 cores.
for t in gaits calibration value_json value_bin grid_file; do
  echo "== $t ($secs s)"
  cargo +nightly fuzz run --sanitizer none -O "$t" "$corpus/$t" -- \
    -max_total_time="$secs" -max_len=1048576 -print_final_stats=1 2>&1 | grep -E "^(#|Done|stat::|==|INFO: (seed|-max))|panicked|crash" | tail -6
done
