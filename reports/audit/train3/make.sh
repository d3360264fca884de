#!/bin/bash
# Issue 42 item 4: the training audits again, with the stronger search (control::plan_search).
# Same states as reports/audit/train/ (same seeds; d*/e* drawn inside the round-1 witness value,
# as they were), plus f*: 150 uniform states the shipped value calls inside, per gait.
# Resumable: a finished file is skipped.
set -u
cd /work/main
B=target/release/gaitreach
OUT=reports/audit/train3
mkdir -p $OUT
run() { f=$1; shift; [ -s $OUT/$f.json ] && return; echo "[$(date +%T)] $f: $*"; $B audit "$@" --out $OUT/$f.json.tmp >/dev/null && mv $OUT/$f.json.tmp $OUT/$f.json; }
# d*, e*: inside-only of the witness value, cheap (most states are witnessed at once)
for f in reports/audit/train/d*.json reports/audit/train/e*.json; do
  n=$(basename $f .json); args=$(python3 -c "import json,sys;c=json.load(open('$f'))['command'].split();i=c.index('--out');a=c[2:i];j=a.index('--budget');del a[j:j+2];print(' '.join(a))")
  run $n $args --value reports/models/witness/value.json --budget 2000
done
# f*: inside-only of the shipped value, every gait
i=0
for b in $(python3 -c "import json;print(' '.join(str(g['beta']) for g in json.load(open('assets/gaits.json'))['gaits']))"); do
  i=$((i+1)); run f$b --beta $b --calibration none --inside-only --uniform --samples 150 --seed $((7300+i)) --budget 2000
done
# b*, c*: uniform states of the test domain, at 1,000 rollouts (the convergence study: 50 of 52 reach witnesses by 1,000)
for f in reports/audit/train/b*.json reports/audit/train/c*.json; do
  n=$(basename $f .json); args=$(python3 -c "import json,sys;c=json.load(open('$f'))['command'].split();i=c.index('--out');a=c[2:i];j=a.index('--budget');del a[j:j+2];print(' '.join(a))")
  run $n $args --budget 1000
done
echo "[$(date +%T)] done"
