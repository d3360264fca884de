#!/usr/bin/env bash
# Same-day comparison of the walker and OSP bench binaries against an older commit.
#
#   benches/against.sh BASE [RUNS]        e.g. benches/against.sh 8610d4e 5
#
# This box's speed changes from day to day (the same binary has read 2,679x and 6,749x
# real time), so a figure only compares with one measured beside it. The script builds
# BASE's `walker` and `osp` benches in a scratch worktree, builds the checkout's, then runs
# them alternately RUNS times (default 3), each from its own tree (they embed their own
# assets), and prints every run and the medians with the ratio new / base.
set -euo pipefail
base="${1:?usage: benches/against.sh BASE [RUNS]}"
runs="${2:-3}"
root="$(cd "$(dirname "$0")/.." && pwd)"
cache="${GAITREACH_AGAINST_CACHE:-$HOME/.cache/gaitreach/against}"
mkdir -p "$cache"
tree="$cache/tree-$base"
if [ ! -d "$tree" ]; then
  git -C "$root" worktree add --detach "$tree" "$base" >/dev/null
fi

# Builds the two benches of a tree and prints their executables (walker, then osp).
build() {
  CARGO_TARGET_DIR="$2" cargo bench --manifest-path "$1/Cargo.toml" --no-run \
    --bench walker --bench osp --message-format=json 2>/dev/null |
    python3 -c '
import json, sys
exes = {}
for line in sys.stdin:
    try:
        m = json.loads(line)
    except ValueError:
        continue
    if m.get("reason") == "compiler-artifact" and m.get("executable"):
        exes[m["target"]["name"]] = m["executable"]
print(exes["walker"], exes["osp"])'
}
echo "building $base and the checkout (release)..." >&2
read -r base_walker base_osp < <(build "$tree" "$cache/target-base")
read -r new_walker new_osp < <(build "$root" "${CARGO_TARGET_DIR:-$root/target}")

# The figure of one run: × real time of the π0 loop, or the OSP step's median (ms).
walker() { (cd "$1" && "$2" --bench 2>&1) | sed -n 's/^closed loop under π0 (1 ms hold): \([0-9.]*\)x.*/\1/p'; }
osp() { (cd "$1" && "$2" --bench --study 0 2>&1) | sed -n 's/^OSP control step.*median \([0-9.]*\) ms.*/\1/p'; }

declare -a bw nw bo no
for i in $(seq "$runs"); do
  bw+=("$(walker "$tree" "$base_walker")")
  nw+=("$(walker "$root" "$new_walker")")
  bo+=("$(osp "$tree" "$base_osp")")
  no+=("$(osp "$root" "$new_osp")")
  echo "run $i: π0 loop ${bw[-1]}x (base) ${nw[-1]}x (new); OSP step ${bo[-1]} ms (base) ${no[-1]} ms (new)"
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
mbw=$(median "${bw[@]}"); mnw=$(median "${nw[@]}"); mbo=$(median "${bo[@]}"); mno=$(median "${no[@]}")
echo "medians of $runs: π0 loop $mbw x -> $mnw x ($(awk "BEGIN {printf \"%.2f\", $mnw / $mbw}")x faster)"
echo "                  OSP step $mbo ms -> $mno ms ($(awk "BEGIN {printf \"%.2f\", $mbo / $mno}")x faster)"
