#!/bin/bash
# h -> h/2 narrow-band teachers (one torque switch per step, test domain) at the training gaits,
# V saved every 0.1 s; resumable: a finished grid file is skipped.
set -e
B=${B:-target/release/gaitreach}
BOX="--lo=-0.312,-1.04,-1.6,-2.6 --hi=0.312,1.04,1.0,2.8"
cd "$(dirname "$0")/../../.."
for BETA in 0.072 0.08295 0.0939 0.10485 0.1377 0.145 0.12675; do
  C="--beta $BETA --horizon 0.5 $BOX --dt 0.05 --hold 0.002 --slice gait --segments 2"
  P=runs/sup4/b$BETA
  [ -f ${P}_h.grid ] || /usr/bin/time -v $B grid $C --grid 25,81,27,28 --out ${P}_h.grid > ${P}_h.log 2>&1
  [ -f ${P}_h2.grid ] || /usr/bin/time -v $B grid $C --grid 49,161,53,55 --band ${P}_h.grid --band-below 0.9 --save-times 0.1,0.2,0.3,0.4 --out ${P}_h2.grid > ${P}_h2.log 2>&1
done
echo done > runs/sup4/solve.done
