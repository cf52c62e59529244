#!/usr/bin/env python3
"""Across independently trained policies (results/history/faults.md, "Held-out seeds"): for every robot
with several seeds' fault sweeps, each predictor's Spearman ρ with the measured drop per seed,
their mean ± standard deviation, and one ρ pooled over every policy's faults (the runtime's
severity against the drop as a share of that policy's nominal return), with a permutation
p-value that shuffles the drops within each policy (10,000 rounds, seeded); and the same pooled
over every robot's policies.

    python3 tools/reports/seeds.py [results/reports/faults]
    python3 tools/reports/seeds.py results/reports/critic      # the critics' value loss beside the rest

Standard library only; reads `faults.json` (schema gnrel-faults v2). The predictors other than
the severity are taken with the fault's mode weight (`predictors_mode_weighted`): the severity's
footing."""
import random
import statistics as st
import sys
from sweeps import load_sweeps

PREDICTORS = [("thesis read-out", "thesis"), ("gradient × input", "gradient_x_input"), ("occlusion", "occlusion"),
              ("applied relevance", "applied_relevance"), ("joint power", "power"), ("joint torque", "torque"),
              ("critic value loss", "critic_value_loss"), ("critic value loss in mode", "critic_value_loss_in_mode")]


def ranks(v):
    order = sorted(range(len(v)), key=lambda i: v[i])
    r = [0.0] * len(v)
    i = 0
    while i < len(v):
        j = i
        while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = (i + j) / 2
        i = j + 1
    return r


def spearman(x, y):
    rx, ry = ranks(x), ranks(y)
    mx, my = st.fmean(rx), st.fmean(ry)
    c = sum((a - mx) * (b - my) for a, b in zip(rx, ry))
    return c / ((sum((a - mx) ** 2 for a in rx) * sum((b - my) ** 2 for b in ry)) ** 0.5)


def pooled(groups, rounds=10_000, seed=7):
    """ρ over all (score, drop share) points, and the one-sided p of a ρ that large when the
    drops are shuffled within each group (policy)."""
    xs = [x for g in groups for x, _ in g]
    rho = spearman(xs, [y for g in groups for _, y in g])
    rng = random.Random(seed)
    hits = 0
    for _ in range(rounds):
        ys = []
        for g in groups:
            d = [y for _, y in g]
            rng.shuffle(d)
            ys += d
        hits += spearman(xs, ys) >= rho
    return rho, (hits + 1) / (rounds + 1), len(xs)


def main():
    robots = load_sweeps(sys.argv)
    for env, sweeps in robots.items():
        if len(sweeps) < 2:
            continue
        names = list(sweeps)
        print(f"\n{env}: {len(names)} policies ({', '.join(names)})\n")
        print("| predictor | kind | mean ± sd of ρ | per policy |")
        print("|---|---|---|---|")
        for kind in ("sensor", "actuator"):
            rows = [("**severity**", [sweeps[n]["correlation"][kind]["spearman"] for n in names])]
            for label, p in PREDICTORS:
                # A predictor some sweeps lack (critic_value_loss needs `--critic`) is left out.
                if all(kind in sweeps[n]["predictors_mode_weighted"].get(p, {}) for n in names):
                    rows.append((label, [sweeps[n]["predictors_mode_weighted"][p][kind]["spearman"] for n in names]))
            for label, v in rows:
                print(f"| {label} | {kind} | {st.fmean(v):+.2f} ± {st.stdev(v):.2f} | {' / '.join(f'{x:+.2f}' for x in v)} |")
        for kind in ("sensor", "actuator", None):
            groups = [[(f["predicted"]["score"], f["drop_share"]) for f in sweeps[n]["faults"] if kind is None or f["kind"] == kind] for n in names]
            rho, p, n = pooled(groups)
            print(f"\nseverity vs drop share pooled over the {len(names)} policies, {kind or 'both kinds'}: ρ {rho:+.2f} (n {n}, p {p:.4f})", end="")
        print()
    every = [r for sweeps in robots.values() for r in sweeps.values()]
    print(f"\nevery robot ({len(every)} policies of {len(robots)} robots), severity vs drop share, each policy's drops shuffled within it:")
    for kind in ("sensor", "actuator", None):
        groups = [[(f["predicted"]["score"], f["drop_share"]) for f in r["faults"] if kind is None or f["kind"] == kind] for r in every]
        rho, p, n = pooled(groups)
        print(f"  {kind or 'both kinds'}: ρ {rho:+.2f} (n {n}, p {p:.4f})")


if __name__ == "__main__":
    main()
