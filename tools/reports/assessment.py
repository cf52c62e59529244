#!/usr/bin/env python3
"""The assessment's figures (issue #22), from the committed sweeps alone (~1 s, no gnrel run):

1. In distribution: every tabled blob (policies/ and results/reports/assess/NAME/policy.gnrl)
   swept on fresh seeds 1000.. (results/reports/assess/NAME/faults.json) — the printed level
   against the measured band, Spearman rho per kind, beside the relevance severity; and the drift
   figure's false alarms on those fresh fault-free episodes.
2. Under domain shift: the shipped blobs swept on changed robots (results/reports/shifts/) — every
   live-adjustment candidate side by side, chosen on the design shift types and reported on the
   held-out ones; the drift figure's hits where the table's level is wrong.

Usage: python3 tools/reports/assessment.py [--markdown]
"""
import glob
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import seeds  # noqa: E402  (the one Spearman ρ of tools/reports/)

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
R = os.path.join(ROOT, "results", "reports")
BANDS = [0.10, 0.30, 0.60]
LEVELS = ["negligible", "minor", "major", "critical"]
# Shift types the live adjustment is chosen on; the others are held out of every choice.
DESIGN = ["mass", "friction", "actuator", "damping", "obs-noise"]
HELD_OUT = ["obs-delay", "random"]
# Kinds of change added after every choice above was made: held out of all of them.
NEW_KINDS = ["slope", "gravity", "payload", "joint-friction", "latency", "dropout", "combination"]


def kind_of(spec):
    return "combination" if "+" in spec else spec.split("=")[0]


def level(loss):
    return LEVELS[sum(loss >= b for b in BANDS)]


def spearman(x, y):
    """Spearman ρ (seeds.py's), NaN for fewer than three points or a constant side."""
    if len(x) < 3 or len(set(x)) < 2 or len(set(y)) < 2:
        return float("nan")
    return seeds.spearman(x, y)


def load(p):
    with open(p) as f:
        return json.load(f)


def robot_of(name):
    return name.split("_s")[0] if "_s" in name else name


def fault_key(f):
    return f["fault"]


def profile_share(profile, f, index):
    return (profile["sensor"] if f["kind"] == "sensor" else profile["actuator"])[index]


def index_of(f, report):
    """The component (sensor) or action (actuator) index of a fault, by its target's order in
    the report's faults (faults are swept component by component, then actuator by actuator)."""
    targets = []
    for g in report["faults"]:
        if g["kind"] == f["kind"] and g["target"] not in targets:
            targets.append(g["target"])
    return targets.index(f["target"])


def candidates(report, table_sweep):
    """Each candidate's prediction (a loss-scale figure or a score) per fault, and whether it
    has levels: the static table; the table scaled by the live relevance profile against the
    recorded one; the relevance severity (its levels from the blob's thresholds); joint power."""
    live, recorded = report["profile"], table_sweep["profile"]
    out = {"table": [], "table_x_profile": [], "relevance": [], "power": []}
    for f in report["faults"]:
        i = index_of(f, report)
        t = f["predicted"]["score"]
        rec = profile_share(recorded, f, i)
        out["table"].append((t, f["predicted"]["level"]))
        scaled = t * (profile_share(live, f, i) / rec if rec > 0 else 1.0)
        out["table_x_profile"].append((scaled, level(scaled)))
        rs = f["relevance_severity"]
        out["relevance"].append((rs["score"], rs["level"]))
        p = f["predictors"].get("power")
        out["power"].append((p * f["mode_weight"], None) if p is not None else None)
    return out


def score(report, preds):
    """(level agreement share or None, rho sensor, rho actuator) of one candidate."""
    faults = report["faults"]
    have = [(p, f) for p, f in zip(preds, faults) if p is not None]
    lv = [p[1] == f["measured_band"] for p, f in have if p[1] is not None]
    by = {}
    for kind in ("sensor", "actuator"):
        xs = [(p[0], f["drop"]) for p, f in have if f["kind"] == kind]
        by[kind] = spearman([a for a, _ in xs], [b for _, b in xs]) if xs else float("nan")
    return (sum(lv) / len(lv) if lv else None, by["sensor"], by["actuator"])


def fmt(x, pct=False):
    if x is None or x != x:
        return "—"
    return f"{100 * x:.0f} %" if pct else f"{x:+.2f}"


def in_distribution():
    print("## In distribution: tabled blobs on fresh seeds 1000.. (results/reports/assess/)\n")
    print("| policy | faults | level = band (assessment) | within its printed range | ρ sensor | ρ actuator | relevance: level = band | ρ sensor | ρ actuator | fresh episodes over the drift threshold |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    totals = {}
    alarms = {}
    for p in sorted(glob.glob(os.path.join(R, "assess", "*", "faults.json"))):
        name = os.path.basename(os.path.dirname(p))
        r = load(p)
        fs = r["faults"]
        agree = sum(f["predicted"]["level"] == f["measured_band"] for f in fs)
        within = sum(LEVELS.index(f["predicted"]["levels"][0]) <= LEVELS.index(f["measured_band"]) <= LEVELS.index(f["predicted"]["levels"][1]) for f in fs)
        c, rel = r["correlation"], r["relevance"]
        t = r["table"]
        over, eps = t["episodes_exceeding"], len(t["episode_drifts"])
        rob = robot_of(name)
        a = totals.setdefault(rob, [0, 0])
        a[0] += agree
        a[1] += len(fs)
        b = alarms.setdefault(rob, [0, 0])
        b[0] += over
        b[1] += eps
        print(f"| {name} | {len(fs)} | {agree}/{len(fs)} ({100 * agree / len(fs):.0f} %) | {within}/{len(fs)} | {c['sensor']['spearman']:+.3f} | {c['actuator']['spearman']:+.3f} | {rel['level_agreement']['matching']}/{len(fs)} | {rel['correlation']['sensor']['spearman']:+.2f} | {rel['correlation']['actuator']['spearman']:+.2f} | {over}/{eps} |")
    print()
    for rob in totals:
        a, b = totals[rob], alarms[rob]
        print(f"- {rob}: levels {a[0]}/{a[1]} ({100 * a[0] / a[1]:.1f} %); drift false alarms {b[0]}/{b[1]} fresh nominal episodes ({100 * b[0] / max(b[1], 1):.1f} %)")
    print()
    # The drift margin: fresh episodes over margin × the table sweep's largest single-episode drift.
    for margin in (1.0, 1.5, 2.0):
        per = {}
        for p in sorted(glob.glob(os.path.join(R, "assess", "*", "faults.json"))):
            name = os.path.basename(os.path.dirname(p))
            largest = max(load(os.path.join(R, "faults", name, "faults.json"))["drift"]["episodes"])
            fresh = load(p)["table"]["episode_drifts"]
            c = per.setdefault(robot_of(name), [0, 0])
            c[0] += sum(d > margin * largest for d in fresh)
            c[1] += len(fresh)
        print(f"- drift margin {margin}: fresh nominal episodes over the threshold — " + ", ".join(f"{k} {v[0]}/{v[1]}" for k, v in per.items()))
    print()


def shifts():
    print("## Under domain shift: the shipped blobs on changed robots, fresh seeds 2000.. (results/reports/shifts/)\n")
    rows = []
    for p in sorted(glob.glob(os.path.join(R, "shifts", "*", "*", "faults.json"))):
        robot = os.path.basename(os.path.dirname(os.path.dirname(p)))
        spec = os.path.basename(os.path.dirname(p))
        r = load(p)
        base = load(os.path.join(R, "faults", robot, "faults.json"))
        c = candidates(r, base)
        kind = kind_of(spec)
        rows.append((robot, spec, kind, r, {k: score(r, v) for k, v in c.items()}))
    if not rows:
        print("(no shift sweeps yet)\n")
        return
    names = ["table", "table_x_profile", "relevance", "power"]
    head = " | ".join(f"{n}: levels / ρ s / ρ a" for n in names)
    print(f"| robot | shift | nominal return | {head} | drift (threshold) | single episodes over it | table levels wrong | of them drift exceeded |")
    print("|---|---|---|" + "---|" * len(names) + "---|---|---|---|")
    hits = {"design": [0, 0], "held out": [0, 0]}
    agg = {g: {n: [] for n in names} for g in ("design", "held out")}
    for robot, spec, kind, r, s in rows:
        group = "design" if kind in DESIGN else "held out"
        cells = []
        for n in names:
            lv, rs, ra = s[n]
            cells.append(f"{fmt(lv, True)} / {fmt(rs)} / {fmt(ra)}")
            agg[group][n].append(s[n])
        t = r["table"]
        wrong = [f for f in r["faults"] if f["predicted"]["level"] != f["measured_band"]]
        flagged = len(wrong) if t["drift_exceeded"] else 0
        hits[group][0] += flagged
        hits[group][1] += len(wrong)
        eps = hits.setdefault("episodes " + group, [0, 0])
        eps[0] += t["episodes_exceeding"]
        eps[1] += len(t["episode_drifts"])
        print(f"| {robot} | {spec}{' (held out)' if group == 'held out' else ''} | {r['nominal']['return_mean']:.1f} | {' | '.join(cells)} | {t['drift']:.4f} ({t['drift_threshold']:.4f}){' exceeded' if t['drift_exceeded'] else ''} | {t['episodes_exceeding']}/{len(t['episode_drifts'])} | {len(wrong)}/{len(r['faults'])} | {flagged}/{len(wrong)} |")
    print()
    for g in ("design", "held out"):
        parts = []
        for n in names:
            v = [x for x in agg[g][n]]
            lv = [x[0] for x in v if x[0] is not None]
            rs = [x[1] for x in v if x[1] == x[1]]
            ra = [x[2] for x in v if x[2] == x[2]]
            mean = lambda a: sum(a) / len(a) if a else float("nan")
            parts.append(f"{n}: levels {fmt(mean(lv), True) if lv else '—'}, ρ sensor {fmt(mean(rs))}, ρ actuator {fmt(mean(ra))}")
        h, e = hits[g], hits.get("episodes " + g, [0, 0])
        print(f"- {g} shift types, mean over robots and shifts — " + "; ".join(parts) + f"; drift exceeded for {h[0]}/{h[1]} faults whose table level is wrong; single shifted episodes over the threshold {e[0]}/{e[1]}")
    failing = [(robot, spec, r["table"]["drift_exceeded"]) for robot, spec, _, r, sc in rows if sc["table"][0] is not None and sc["table"][0] < 0.8]
    holding = [(robot, spec, r["table"]["drift_exceeded"]) for robot, spec, _, r, sc in rows if sc["table"][0] is not None and sc["table"][0] >= 0.8]
    print(f"- shifted conditions where the table's level agreement falls below 80 %: {len(failing)}; the drift exceeded its threshold in {sum(x[2] for x in failing)} of them; "
          f"where the table holds (≥ 80 %): {len(holding)}, drift exceeded in {sum(x[2] for x in holding)}")
    print()
    # The choice, made on the design types only.
    d = agg["design"]
    t_lv = sum(x[0] for x in d["table"]) / len(d["table"])
    a_lv = sum(x[0] for x in d["table_x_profile"]) / len(d["table_x_profile"])
    keep = a_lv >= t_lv + 0.05
    print(f"Choice on the design shift types: table_x_profile {100 * a_lv:.1f} % vs table {100 * t_lv:.1f} % level agreement — "
          + ("the live adjustment is kept (≥ 5 points better)." if keep else "the live adjustment does not beat the table by 5 points: the table is what the runtime prints."))
    print()


def conditions():
    """What the robot itself can tell (`gnrel eval --shift`, eval.json beside each shift sweep):
    per condition, the share of single episodes whose relevance drift exceeds the table's
    threshold, the detector's physics read-out, against whether the table's levels hold."""
    print("## What the robot can tell of its conditions (`gnrel eval --shift`, eval.json beside each sweep)\n")
    print("| robot | shift | group | nominal return (as built) | table levels in band | episodes over the drift threshold | physics read-out | says |")
    print("|---|---|---|---|---|---|---|---|")
    groups = {}
    for p in sorted(glob.glob(os.path.join(R, "shifts", "*", "*", "eval.json"))):
        d = os.path.dirname(p)
        robot, spec = os.path.basename(os.path.dirname(d)), os.path.basename(d)
        fj = os.path.join(d, "faults.json")
        if not os.path.exists(fj):
            continue
        r, e = load(fj), load(p)
        base = load(os.path.join(R, "faults", robot, "faults.json"))
        lv = score(r, candidates(r, base)["table"])[0]
        kind = kind_of(spec)
        group = "design" if kind in DESIGN else ("held out (new kinds)" if kind in NEW_KINDS else "held out")
        eps = e.get("conditions") or []
        over = sum(1 for w in eps if w.get("drift_exceeded"))
        says = over * 2 > len(eps)
        ret, built = r["nominal"]["return_mean"], base["nominal"]["return_mean"]
        performs = built <= 0 or ret >= 0.5 * built
        physics = eps[-1]["physics"] if eps else float("nan")
        g = groups.setdefault(group, {"fail": [0, 0], "hold": [0, 0]})
        if lv is not None:
            k = "fail" if lv < 0.8 else "hold"
            g[k][1] += 1
            g[k][0] += says
        print(f"| {robot} | {spec} | {group} | {ret:.1f} ({built:.1f}){'' if performs else ', falls below half'} | {fmt(lv, True)} | {over}/{len(eps)} | {physics:.2f} | {'changed: assessment unreliable' if says else 'as measured'} |")
    print()
    for group, g in groups.items():
        f, h = g["fail"], g["hold"]
        print(f"- {group}: of the conditions where the table's levels fall below 80 %, {f[0]}/{f[1]} said changed; of those where they hold, {h[0]}/{h[1]}")
    print()


if __name__ == "__main__":
    in_distribution()
    shifts()
    conditions()
