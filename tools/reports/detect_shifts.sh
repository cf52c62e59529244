#!/usr/bin/env bash
# The runtime detector on the shipped HalfCheetah and Walker2d under the kinds of change added
# after every detector choice (held out): each shifted nominal episode follows one commissioning
# episode under the same change, and its false fault alarms are counted (detect.json, `shifted`).
#   results/reports/detect-shifts/ROBOT/   `gnrel detect --episodes 4 --shifts …`
# Resumable (a report that exists is skipped).
set -euo pipefail
cd "$(dirname "$0")/../.."
G=${GNREL:-target/release/gnrel}
SHIFTS="friction=1.6,slope=5,joint-friction=1,payload=5,dropout=0.2,latency=2,mass=1.1+slope=3+dropout=0.1"
mkdir -p results/reports/detect-shifts
for r in half_cheetah walker2d; do
  [ -f "results/reports/detect-shifts/$r/detect.json" ] && continue
  "$G" detect --policy "policies/$r.gnrl" --episodes 4 --seed 0 --threads 1 --shifts "$SHIFTS" \
    --out "results/reports/detect-shifts/$r" >"results/reports/detect-shifts/$r.log" 2>&1
done
echo "== done $(date -u +%H:%M:%S)"
