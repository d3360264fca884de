#!/usr/bin/env python3
"""Grid-teacher convergence table from `gaitreach audit --grid F --states paper --json`
files: test-grid BRT share per grid, membership moved and IoU against the next refinement,
and agreement with the trajectory witnesses of a reach audit at the same beta.

usage: scripts/grid_convergence.py WITNESS_AUDIT.json NAME=AUDIT.json [NAME=AUDIT.json ...]
Pairs "A>B" given with --pair A,B are compared (B the refinement of A)."""
import json
import sys


def key(x):
    return tuple(round(v, 9) for v in x)


def load(path):
    d = json.load(open(path))
    return {key(s["x"]): bool(s["value_inside"]) for s in d["states"]}


def main(argv):
    pairs = []
    args = []
    it = iter(argv)
    for a in it:
        if a == "--pair":
            pairs.append(tuple(next(it).split(",")))
        else:
            args.append(a)
    wit = json.load(open(args[0]))
    witnessed = {key(s["x"]) for s in wit["states"] if s["witness"]}
    sampled = {key(s["x"]) for s in wit["states"]}
    grids = {}
    for a in args[1:]:
        name, path = a.split("=", 1)
        grids[name] = load(path)
    print("| grid | test-grid states inside | share | witnessed states inside (of %d) |" % len(witnessed))
    print("|---|---|---|---|")
    for name, m in grids.items():
        n_in = sum(m.values())
        w_in = sum(1 for k in witnessed if m.get(k, False))
        print(f"| {name} | {n_in} | {100 * n_in / len(m):.2f} % | {w_in} |")
    if pairs:
        print()
        print("| coarse → fine | moved (of all test states) | IoU |")
        print("|---|---|---|")
        for a, b in pairs:
            ma, mb = grids[a], grids[b]
            moved = sum(1 for k in ma if ma[k] != mb.get(k, False))
            inter = sum(1 for k in ma if ma[k] and mb.get(k, False))
            union = sum(1 for k in ma if ma[k] or mb.get(k, False))
            print(f"| {a} → {b} | {moved} ({100 * moved / len(ma):.2f} %) | {inter / max(union, 1):.3f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
