#!/usr/bin/env bash
# One-shot training measurement for a GPU machine (issue 15): samples per second of one full
# training step for widths 64/128/256/512 on flex (the CPU) and on wgpu (the GPU), and the
# wall time of a fixed fraction of configs/paper.toml on wgpu. Writes everything under OUT.
#
#   scripts/gpu-bench.sh [OUT]          (default: $OUT, else runs/gpu-bench)
#
# The machine may have no network and no Rust toolchain: build both binaries here first and
# bring them along (the device tool's `carry`), e.g.
#   cargo build --release --features wgpu
#   cargo bench --no-run --features wgpu --bench train   # prints the bench executable
#   mkdir -p runs/gpu-bin && cp "$CARGO_TARGET_DIR"/release/gaitreach runs/gpu-bin/ &&
#     cp <that executable> runs/gpu-bin/train-bench
# then run with GPU_BIN=runs/gpu-bin (carry runs/gpu-bin). Without GPU_BIN it builds them.
#
# Knobs: PAPER_ITERS iterations per sub-interval of the paper fraction (default 25, i.e.
# 100 of paper.toml's 80,000 iterations: 1/800), GPU_BATCH the large-batch bench (default
# 32768 PDE rows), SKIP_FLEX=1 to skip the CPU rows.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-${OUT:-runs/gpu-bench}}"
mkdir -p "$out"
paper_iters="${PAPER_ITERS:-25}"
gpu_batch="${GPU_BATCH:-32768}"
step() { printf '\n== %s (%s)\n' "$1" "$(date -u +%H:%M:%S)" | tee -a "$out/summary.txt"; }

if [ -n "${GPU_BIN:-}" ]; then
    gaitreach="$GPU_BIN/gaitreach"
    bench="$GPU_BIN/train-bench"
else
    export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/gaitreach/target}"
    cargo build --release --features wgpu
    gaitreach="$CARGO_TARGET_DIR/release/gaitreach"
    bench="$(cargo bench --no-run --features wgpu --bench train --message-format=json 2>/dev/null |
        sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -1)"
fi
for b in "$gaitreach" "$bench"; do
    [ -x "$b" ] || { echo "error: $b is not an executable (see the header)" >&2; exit 2; }
done

step "machine"
{
    date -u
    uname -a
    nproc
    command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv
    ls /usr/share/vulkan/icd.d /etc/vulkan/icd.d 2>/dev/null || echo "no Vulkan ICD directory"
} 2>&1 | tee "$out/machine.txt" | tee -a "$out/summary.txt"

# The bench prints the adapter it opened in its backend column ("wgpu on <name>"); a
# missing adapter stops the script here with wgpu's reason.
step "samples/s, batch 2048 PDE + 512 reset pairs: wgpu"
"$bench" 64,128,256,512 --backend wgpu --batch 2048 --only-step 2>&1 | tee "$out/bench-wgpu-2048.md" | tee -a "$out/summary.txt"
if [ "${SKIP_FLEX:-0}" != 1 ]; then
    step "samples/s, batch 2048 PDE + 512 reset pairs: flex ($(nproc) cores)"
    "$bench" 64,128,256,512 --backend flex --batch 2048 --only-step 2>&1 | tee "$out/bench-flex-2048.md" | tee -a "$out/summary.txt"
fi
step "samples/s, batch $gpu_batch PDE + $((gpu_batch / 4)) reset pairs: wgpu"
"$bench" 64,128,256,512 --backend wgpu --batch "$gpu_batch" --only-step 2>&1 | tee "$out/bench-wgpu-$gpu_batch.md" | tee -a "$out/summary.txt"

# A fixed fraction of configs/paper.toml: the same network, batch and losses, every
# sub-interval (sub-interval k also evaluates k frozen networks for its anchors), with
# `iterations` cut to PAPER_ITERS; the full run is 20000 / PAPER_ITERS times as long (an
# over-estimate: the fraction includes wgpu's kernel compilation and autotuning).
step "configs/paper.toml, $paper_iters of 20000 iterations per sub-interval, wgpu"
frac="$out/paper-fraction.toml"
sed -e "s/^iterations = .*/iterations = $paper_iters/" -e 's/^name = .*/name = "paper-fraction"/' \
    -e 's/^checkpoint_every = .*/checkpoint_every = 1000000/' configs/paper.toml > "$frac"
rm -rf "$out/paper-fraction"
start=$(date +%s.%N)
"$gaitreach" train --backend wgpu --config "$frac" --out "$out/paper-fraction" --quiet 2>&1 |
    tail -n 20 | tee "$out/paper-fraction.log"
end=$(date +%s.%N)
python3 - "$out" "$paper_iters" "$start" "$end" <<'EOF' | tee -a "$out/summary.txt"
import json, sys
out, iters, start, end = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
state = json.load(open(f"{out}/paper-fraction/checkpoint/state.json"))
train_s = state["wall_s"]
scale = 20000 / iters
rows = [json.loads(l) for l in open(f"{out}/paper-fraction/losses.jsonl")]
sps = [r["samples_per_s"] for r in rows if r["samples_per_s"] > 0]
print(f"paper fraction: {state['total_iterations']} iterations, training {train_s:.1f} s "
      f"(process {end - start:.1f} s); last window {sps[-1] if sps else 0:.0f} samples/s")
print(f"configs/paper.toml on wgpu, extrapolated x{scale:.0f}: {train_s * scale / 3600:.2f} h")
EOF
step "done: $out/summary.txt"
