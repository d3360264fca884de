#!/bin/bash
# Issue 42 item 4, round 2: 150 uniform states per gait that the round-1 value (reports/models/witness3/, made as runs/ft3/asset)
# calls inside, audited with the stronger search (2,000 rollouts). Resumable.
set -u
cd /work/main
B=target/release/gaitreach
OUT=reports/audit/train3
i=0
for b in $(python3 -c "import json;print(' '.join(str(g['beta']) for g in json.load(open('assets/gaits.json'))['gaits']))"); do
  i=$((i+1)); f=g$b
  [ -s $OUT/$f.json ] && continue
  echo "[$(date +%T)] $f"
  $B audit --beta $b --calibration none --inside-only --uniform --samples 150 --seed $((7400+i)) --budget 2000 --value reports/models/witness3/value.json --out $OUT/$f.json.tmp >/dev/null && mv $OUT/$f.json.tmp $OUT/$f.json
done
echo "[$(date +%T)] done"
