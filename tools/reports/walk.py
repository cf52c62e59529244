"""Walking figures of a locomotion policy from `gnrel trace` lines on stdin: per episode the
steps it ran, whether it fell (terminated), its return and its mean forward speed (the trunk's
x travelled over the episode's duration, `dt` seconds a step); then the counts the Go1 goal
reads (episodes of the full length without a fall at a mean speed of at least 0.5 m/s).

    target/release/gnrel --robot ROBOT.toml trace --policy P.gnrl --steps 10000 --seed 100 \
        | .venv/bin/python tools/reports/walk.py --dt 0.05 --episodes 10 --length 1000
"""
import argparse
import json
import sys

ap = argparse.ArgumentParser()
ap.add_argument("--dt", type=float, required=True)
ap.add_argument("--episodes", type=int, required=True)
ap.add_argument("--length", type=int, required=True)
a = ap.parse_args()
eps = {}
for line in sys.stdin:
    d = json.loads(line)
    e = eps.setdefault(d["episode"], {"steps": 0, "ret": 0.0, "x0": None, "x": None, "fell": False})
    if e["x0"] is None:
        e["x0"] = d["qpos"][0]
    e["steps"] += 1
    e["ret"] += d["reward"]
    e["x"] = d["qpos"][0]
    e["fell"] = e["fell"] or bool(d.get("terminated"))
rows = [eps[k] for k in sorted(eps)][: a.episodes]
good = 0
for i, e in enumerate(rows):
    speed = (e["x"] - e["x0"]) / (e["steps"] * a.dt)
    full = e["steps"] >= a.length and not e["fell"]
    good += full and speed >= 0.5
    print(f"episode {i}: {e['steps']} steps, {'fell' if e['fell'] else 'up'}, return {e['ret']:.1f}, mean forward speed {speed:.2f} m/s")
falls = sum(e["fell"] for e in rows)
print(f"{len(rows)} episodes: {falls} falls; {good} of {len(rows)} ran all {a.length} steps without a fall at >= 0.5 m/s")
