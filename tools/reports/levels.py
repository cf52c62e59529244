#!/usr/bin/env python3
"""Level agreement out of sample, from the committed fault sweeps (results/history/faults.md, "Calibrated
levels"): for every robot with several seeds' sweeps, each seed is held out in turn, `gnrel
calibrate` fits the thresholds to the other seeds' faults (`--faults`) and checks them on the
held-out seed's (`--held-out`), and the agreement it records is read back from the manifest it
writes (into a temporary directory). Beside it, two baselines that use no relevance at all:
every fault printed at the band most common among the other seeds' faults, and at the band most
common for its kind and mode there.

    cargo build --release && python3 tools/reports/levels.py [results/reports/faults]

Reads `faults.json` (schema gnrel-faults v2); runs `target/release/gnrel` (or `$GNREL`)."""
import json
import os
import subprocess
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

from sweeps import load_sweeps, sweeps_root

ROOT = Path(__file__).resolve().parents[2]
GNREL = os.environ.get("GNREL", str(ROOT / "target/release/gnrel"))


def policy_path(policy):
    """A sweep's recorded policy path (relative to the repository when it was swept; the
    committed runs have since moved under results/)."""
    for p in (ROOT / policy, ROOT / "results" / policy):
        if p.is_file():
            return p
    return ROOT / policy


def calibrated_agreement(root, fitted, held, policy):
    """Faults of the `held` sweep in their band at the thresholds `gnrel calibrate` fits to the
    `fitted` sweeps (sweep directory names under `root`)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "calibrated.gnrl"
        args = [GNREL, "calibrate", "--policy", str(policy_path(policy)), "--out", str(out), "--held-out", str(root / held / "faults.json")]
        for name in fitted:
            args += ["--faults", str(root / name / "faults.json")]
        subprocess.run(args, check=True, capture_output=True)
        manifest = json.loads((Path(tmp) / "calibrated.manifest.json").read_text())
        return manifest["provenance"]["calibration"]["held_out"][0]["matching"]


def main():
    root = sweeps_root(sys.argv)
    robots = load_sweeps(sys.argv)
    print("| robot | held-out sweep | faults | calibrated thresholds (fitted on the others) | most common band | most common band of its kind and mode |")
    print("|---|---|---|---|---|---|")
    for env, sweeps in robots.items():
        if len(sweeps) < 2:
            continue
        tot = Counter()
        for held, report in sweeps.items():
            others = [name for name in sweeps if name != held]
            faults = [(f["measured_band"], f"{f['kind']}:{f['mode']}") for f in report["faults"]]
            train = [(f["measured_band"], f"{f['kind']}:{f['mode']}") for name in others for f in sweeps[name]["faults"]]
            cal = calibrated_agreement(root, others, held, report["policy"])
            common = Counter(b for b, _ in train).most_common(1)[0][0]
            maj = sum(b == common for b, _ in faults)
            by_mode = defaultdict(Counter)
            for b, m in train:
                by_mode[m][b] += 1
            mode = sum(b == by_mode[m].most_common(1)[0][0] for b, m in faults if m in by_mode)
            n = len(faults)
            tot.update(cal=cal, maj=maj, mode=mode, n=n)
            print(f"| {env} | {held} | {n} | {cal} ({cal / n:.0%}) | {maj} ({maj / n:.0%}) | {mode} ({mode / n:.0%}) |")
        n = tot["n"]
        print(f"| {env} | **all, each held out once** | {n} | **{tot['cal']} ({tot['cal'] / n:.0%})** | {tot['maj']} ({tot['maj'] / n:.0%}) | {tot['mode']} ({tot['mode'] / n:.0%}) |")


if __name__ == "__main__":
    main()
