"""The committed fault sweeps, for levels.py and seeds.py: every `faults.json` (schema
gnrel-faults v2) under a directory, by robot and sweep name."""
import json
import sys
from collections import defaultdict
from pathlib import Path


def sweeps_root(argv):
    """The sweeps' directory: `argv[1]`, by default results/reports/faults."""
    return Path(argv[1] if len(argv) > 1 else Path(__file__).resolve().parents[2] / "results" / "reports" / "faults")


def load_sweeps(argv):
    """{env: {sweep directory name: report}} under `sweeps_root(argv)`; exits with a message on
    a report older than schema version 2 (its scores are mode-blind)."""
    root = sweeps_root(argv)
    robots = defaultdict(dict)
    for f in sorted(root.glob("*/faults.json")):
        r = json.loads(f.read_text())
        if r.get("schema_version", 1) < 2:
            sys.exit(f"{f}: schema version {r.get('schema_version')}; re-run gnrel faults")
        robots[r["env"]][f.parent.name] = r
    return robots
