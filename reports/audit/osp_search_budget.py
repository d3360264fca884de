#!/usr/bin/env python3
"""The tables of osp_search_budget.md.

    python3 reports/audit/osp_search_budget.py pack runs/osp_budget   # the audits -> .json
    python3 reports/audit/osp_search_budget.py                        # .json -> markdown
"""
import json, math, os, sys

HERE = os.path.dirname(os.path.abspath(__file__))
PACKED = os.path.join(HERE, "osp_search_budget.json")
LEVELS = [0.0, -0.04, -0.07, -0.1]
BASES = [("b1304", "shipped value, β = 0.1304"), ("b1158", "shipped value, β = 0.1158"),
         ("r0720", "refined pipeline value (reports/walkers/paper-refined), β = 0.072")]
VARIANTS = [(512, 128), (1024, 256), (2048, 512), (4096, 1024)]


def pack(d):
    out = []
    for base, title in BASES:
        src = json.load(open(f"{d}/{base}.json"))
        entry = {"name": base, "title": title, "beta": src["beta"], "command": src["command"],
                 "commit": src["commit"], "value_t": [s["value_t"] for s in src["states"]],
                 "witness": [s["witness"] for s in src["states"]], "variants": []}
        for first, retry in VARIANTS:
            a = json.load(open(f"{d}/{base}_{first}_{retry}.json"))
            # --reuse reads the states back through serde_json (within an ulp, not bit for bit).
            assert all(abs(p - q) <= 1e-12 for s, t in zip(a["states"], src["states"])
                       for p, q in zip(s["x"], t["x"]))
            entry["variants"].append({"first": first, "retry": retry, "command": a["command"],
                                      "wall_s": a["wall_s"],
                                      "osp_time": [s["controller_time"] for s in a["states"]]})
        out.append(entry)
    json.dump(out, open(PACKED, "w"), indent=1)


def wilson(k, n, z=1.96):
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return 100 * (c - h), 100 * (c + h)


def table():
    for e in json.load(open(PACKED)):
        n = len(e["value_t"])
        print(f"\n**{e['title']}**: {n} states\n")
        print("| no-plan search (first / retry) | "
              + " | ".join(f"OSP fails, V ≤ {d:g}" for d in LEVELS)
              + " | witnessed among the fails at V ≤ −0.07 | check wall (s) |")
        print("|---" * (len(LEVELS) + 3) + "|")
        for v in e["variants"]:
            cells = []
            for d in LEVELS:
                ins = [i for i in range(n) if e["value_t"][i] <= d]
                fail = [i for i in ins if v["osp_time"][i] is None]
                lo, hi = wilson(len(fail), len(ins))
                cells.append(f"{len(fail)}/{len(ins)} = {100*len(fail)/len(ins):.2f} % [{lo:.1f}, {hi:.1f}]")
            fail = [i for i in range(n) if e["value_t"][i] <= -0.07 and v["osp_time"][i] is None]
            fw = sum(1 for i in fail if e["witness"][i])
            print(f"| {v['first']} / {v['retry']} | " + " | ".join(cells)
                  + f" | {fw} of {len(fail)} | {v['wall_s']:.1f} |")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "pack":
        pack(sys.argv[2])
    else:
        table()
