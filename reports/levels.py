#!/usr/bin/env python3
"""Level agreement out of sample, from the committed fault sweeps (docs/faults.md, "Calibrated
levels"): for every robot with several seeds' sweeps, each seed is held out in turn, the
thresholds are fitted to the other seeds' faults exactly as `gnrel calibrate` fits them (the
[minor, major, critical] cuts between sorted scores under which the most faults print their
measured band, `Level::of`), and the held-out seed's faults are checked at them. Beside it, two
baselines that use no relevance at all: every fault printed at the band most common among the
other seeds' faults, and at the band most common for its kind and mode there.

    python3 reports/levels.py [reports/faults]

Standard library only; reads `faults.json` (schema gnrel-faults v2)."""
import sys
from collections import Counter, defaultdict
from sweeps import load_sweeps

BANDS = ["negligible", "minor", "major", "critical"]


def level(score, t):
    return sum(1 for x in t if score >= x)


def fit(points):
    """The thresholds `gnrel calibrate` fits (src/faults/report.rs, `fit_thresholds`): the
    candidates are 0, the midpoints between consecutive sorted scores, and a cut past every
    score; every (t1 ≤ t2 ≤ t3) is tried in that order and the first with the most points in
    their band wins. Counted with prefix sums: a candidate cut c splits the sorted points at
    the first score ≥ c."""
    xs = sorted(s for s, _ in points)
    cands = [0.0] + [(a + b) / 2 for a, b in zip(xs, xs[1:])] + [max(xs[-1], 1.0) + 1e-6]
    pts = sorted(points)
    n = len(pts)
    # prefix[b][i]: points among the i lowest whose band is b.
    prefix = [[0] * (n + 1) for _ in range(4)]
    for i, (_, b) in enumerate(pts):
        for k in range(4):
            prefix[k][i + 1] = prefix[k][i] + (b == k)
    split = [sum(1 for s, _ in pts if s < c) for c in cands]
    best = (-1, None)
    for i, a in enumerate(split):
        below = prefix[0][a]
        for j in range(i, len(cands)):
            b = split[j]
            minor = prefix[1][b] - prefix[1][a]
            for k in range(j, len(cands)):
                c = split[k]
                m = below + minor + prefix[2][c] - prefix[2][b] + prefix[3][n] - prefix[3][c]
                if m > best[0]:
                    best = (m, (cands[i], cands[j], cands[k]))
    return best[1]


def main():
    robots = {env: {name: [(x["predicted"]["score"], BANDS.index(x["measured_band"]), f"{x['kind']}:{x['mode']}") for x in r["faults"]]
                    for name, r in sweeps.items()}
              for env, sweeps in load_sweeps(sys.argv).items()}
    for env, sweeps in robots.items():
        if len(sweeps) < 2:
            continue
        tot = Counter()
        for held, faults in sweeps.items():
            train = [p for name, ps in sweeps.items() if name != held for p in ps]
            t = fit([(s, b) for s, b, _ in train])
            cal = sum(level(s, t) == b for s, b, _ in faults)
            common = Counter(b for _, b, _ in train).most_common(1)[0][0]
            maj = sum(b == common for _, b, _ in faults)
            by_mode = defaultdict(Counter)
            for _, b, m in train:
                by_mode[m][b] += 1
            mode = sum(b == by_mode[m].most_common(1)[0][0] for _, b, m in faults if m in by_mode)
            n = len(faults)
            tot.update(cal=cal, maj=maj, mode=mode, n=n)
            print(f"| {env} | {held} | {n} | {cal} ({cal / n:.0%}) | {maj} ({maj / n:.0%}) | {mode} ({mode / n:.0%}) |")
        n = tot["n"]
        print(f"| {env} | **all, each held out once** | {n} | **{tot['cal']} ({tot['cal'] / n:.0%})** | {tot['maj']} ({tot['maj'] / n:.0%}) | {tot['mode']} ({tot['mode'] / n:.0%}) |")


if __name__ == "__main__":
    main()
