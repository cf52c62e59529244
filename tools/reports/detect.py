#!/usr/bin/env python3
"""Tabulates the detection sweeps of results/reports/detect/ (tools/reports/detect.sh): per
policy and detector the contract figures of detect.json, per robot the pooled figures, the
runtime detector's detection by onset, and its mode told at the alarm and 10 steps later.
Standard library only; prints Markdown. half_cheetah_s2 is the design policy (the detector's
constants were chosen on it); every other report is held out."""
import json
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2] / "results" / "reports" / "detect"
DESIGN = "half_cheetah_s2"
COSTLY = 0.30


def pct(x):
    return "—" if x is None else f"{100 * x:.1f} %"


def num(x, f="{:.1f}"):
    return "—" if x is None else f.format(x)


def reports():
    for d in sorted(ROOT.iterdir()):
        j = d / "detect.json"
        if d.is_dir() and j.exists():
            yield d.name, json.loads(j.read_text())


def robot(name):
    return name.rsplit("_s", 1)[0] if name.rsplit("_s", 1)[-1].isdigit() else name


def pooled(rs, d):
    """The runtime-style figures of detector d pooled over reports rs (from their trials)."""
    det = tot = top1 = top2 = 0
    sens = [0, 0]
    act = [0, 0]
    delays = []
    fa = steps = 0
    sh_fa = sh_steps = 0
    for _, r in rs:
        loss = {f["fault"]: f["loss"] for f in r["faults"]}
        for t in r["trials"]:
            c = t["calls"][d]
            if t["fault"] is None:
                if t["shift"] is None:
                    fa += c["false_alarms"]
                    steps += t["steps"]
                else:
                    sh_fa += c["false_alarms"] - c["changed_alarms"]
                    sh_steps += t["steps"]
                continue
            fa += c["false_alarms"]
            steps += min(t["onset"], t["steps"])
            l = loss.get(t["fault"])
            if r["cost_from"] == "table" and (l is None or l < COSTLY):
                continue
            tot += 1
            if c["alarm"] is None:
                continue
            det += 1
            delays.append(c["alarm"] - t["onset"])
            kind = t["fault"].split(":")[0]
            # The fault's name without its mode: the detect report names suspects so.
            name = t["fault"]
            for m in (":stuck", ":noisy=", ":bias=", ":weak=", ":occluded", ":blocked"):
                if m in name:
                    name = name[: name.index(m)]
            ok1 = c["suspect"] == name
            ok2 = ok1 or c["runner_up"] == name
            top1 += ok1
            top2 += ok2
            bucket = sens if kind == "sensor" else act
            bucket[0] += ok1
            bucket[1] += 1
    delays.sort()
    med = None
    if delays:
        n = len(delays)
        med = delays[n // 2] if n % 2 else 0.5 * (delays[n // 2 - 1] + delays[n // 2])
    sh = lambda a, b: a / b if b else None
    return {
        "detected": sh(det, tot),
        "n": tot,
        "delay": med,
        "top1": sh(top1, det),
        "top2": sh(top2, det),
        "sensor": sh(*sens),
        "actuator": sh(*act),
        "fa10k": 10_000 * fa / max(steps, 1),
        "fa1k_shift": 1_000 * sh_fa / max(sh_steps, 1),
    }


def main():
    rs = list(reports())
    if not rs:
        sys.exit(f"no reports under {ROOT}")
    names = [d["detector"] for d in rs[0][1]["detectors"]]
    print("## Per policy (the runtime detector; faults costing ≥ 30 %)\n")
    print("| policy | | detected | median delay | top-1 | top-2 | sensor top-1 | actuator top-1 | mode at alarm / +10 | FA / 10k nominal | FA / 1k shifted |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in rs:
        d = r["detectors"][0]
        role = "design" if name == DESIGN else "held out"
        print(
            f"| {name} | {role} | {pct(d['detection_rate'])} | {num(d['median_delay_steps'])} | {pct(d['isolation_top1'])} | {pct(d['isolation_top2'])} "
            f"| {pct(d['isolation_top1_sensor'])} | {pct(d['isolation_top1_actuator'])} | {pct(d['mode_correct'])} / {pct(d['mode_correct_settled'])} "
            f"| {d['false_alarms_per_10k_steps']:.2f} | {d['false_alarms_per_1k_steps_shifted']:.2f} |"
        )
    print("\n## Per robot, pooled over its policies (design policy excluded), every detector\n")
    print("| robot | detector | detected | median delay | top-1 | top-2 | sensor top-1 | actuator top-1 | FA / 10k | FA / 1k shifted |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for rb in sorted({robot(n) for n, _ in rs}):
        group = [(n, r) for n, r in rs if robot(n) == rb and n != DESIGN]
        for k, dn in enumerate(names):
            p = pooled(group, k)
            print(
                f"| {rb} ({len(group)}) | {dn} | {pct(p['detected'])} of {p['n']} | {num(p['delay'])} | {pct(p['top1'])} | {pct(p['top2'])} "
                f"| {pct(p['sensor'])} | {pct(p['actuator'])} | {p['fa10k']:.2f} | {p['fa1k_shift']:.2f} |"
            )
    print("\n## The runtime detector's detection of faults costing ≥ 30 % by onset (held out)\n")
    print("| robot | onset | episodes | detected |")
    print("|---|---|---|---|")
    for rb in sorted({robot(n) for n, _ in rs}):
        by = {}
        for n, r in rs:
            if robot(n) != rb or n == DESIGN:
                continue
            loss = {f["fault"]: f["loss"] for f in r["faults"]}
            for t in r["trials"]:
                if t["fault"] is None or (loss.get(t["fault"]) or 0) < COSTLY:
                    continue
                b = by.setdefault(t["onset"], [0, 0])
                b[0] += t["calls"][0]["alarm"] is not None
                b[1] += 1
        for o in sorted(by):
            print(f"| {rb} | {o} | {by[o][1]} | {pct(by[o][0] / by[o][1])} |")


if __name__ == "__main__":
    main()
