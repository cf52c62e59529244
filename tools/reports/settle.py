#!/usr/bin/env python3
"""Tables that settle their levels, on the crawler (tools/reports/settle.sh's products, ~1 s):
each table's level of every fault against the band the fresh settled sweep measured — the
shipped table (results/reports/faults/crawler, 10 episodes per fault and 10 nominal) and the
settled one (results/reports/settle/crawler-table) — with the episodes behind them and the
faults that fell.

Usage: python3 tools/reports/settle.py
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import seeds  # noqa: E402  (the one Spearman ρ of tools/reports/)

R = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "results", "reports")
BANDS = [0.10, 0.30, 0.60]


def band(x):
    return sum(x >= b for b in BANDS)


def load(*p):
    with open(os.path.join(R, *p)) as f:
        return json.load(f)


fresh = load("settle", "crawler-fresh", "faults.json")
truth = {f["fault"]: f for f in fresh["faults"]}
print(f"fresh settled sweep: seeds {fresh['seed']}.., nominal {len(fresh['nominal']['returns'])} episodes, "
      f"faults {min(len(f['returns']) for f in fresh['faults'])}–{max(len(f['returns']) for f in fresh['faults'])} episodes each\n")
print("| table | nominal episodes | episodes per fault | levels in the fresh band | ρ (loss vs fresh loss) | faults that fell (fall rate > 0) |")
print("|---|---|---|---|---|---|")
for name, path in [("shipped (10 per fault)", ("faults", "crawler", "faults.json")), ("settled (--settle 40)", ("settle", "crawler-table", "faults.json"))]:
    t = load(*path)
    rows = [(f, truth[f["fault"]]) for f in t["faults"] if f["fault"] in truth]
    agree = sum(band(f["loss"]) == band(g["loss"]) for f, g in rows)
    rho = seeds.spearman([f["loss"] for f, _ in rows], [g["loss"] for _, g in rows])
    eps = sorted(len(f["returns"]) for f in t["faults"])
    fell = sum(1 for f in t["faults"] if f.get("fall_rate"))
    print(f"| {name} | {len(t['nominal']['returns'])} | {eps[0]}–{eps[-1]} (median {eps[len(eps) // 2]}) | "
          f"{agree}/{len(rows)} ({100 * agree / len(rows):.0f} %) | {rho:+.2f} | {fell if fell else '— (not recorded then)'} |")
undecided = [f for f in load("settle", "crawler-table", "faults.json")["faults"] if len(f["returns"]) >= 40]
print(f"\nfaults of the settled table that reached the cap (40 episodes): {len(undecided)}")
