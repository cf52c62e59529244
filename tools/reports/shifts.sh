#!/usr/bin/env bash
# Domain-shift sweeps of the shipped, tabled blobs: every fault of every shipped
# policy on a changed robot, on fresh seeds (2000..), so that what the fault table (measured on
# the robot as built, seeds 0..) gets wrong under each shift can be measured
# (`python3 tools/reports/shifts.py` tabulates the candidates).
#   results/reports/shifts/ROBOT/SHIFT/   one `gnrel faults --shift SHIFT` report each, and
#     eval.json: `gnrel eval --shift SHIFT --json` on the same seeds (what the robot itself can
#     tell of the conditions: the relevance drift per episode, the detector's physics read-out)
# Resumable (a report that exists is skipped); two sweeps at a time.
set -euo pipefail
cd "$(dirname "$0")/../.."
G=${GNREL:-target/release/gnrel}
R=results/reports/shifts
SEED=2000
# The first eight were swept first (the design types and the delay and random combinations); the
# kinds after them were added later and are held out of every choice made on the first.
SHIFTS=(mass=1.25 friction=0.7 actuator=0.8 damping=2 obs-noise=0.1 obs-delay random=1 random=2
  friction=1.6 slope=5 payload=5 joint-friction=1 latency=2 dropout=0.2 mass=1.1+slope=3+dropout=0.1)
ROBOTS=("half_cheetah|10" "walker2d|10" "fetch_reach|50")

sweep() {
  local out=$1 blob=$2 episodes=$3 seed=$4 shift=$5
  if [ ! -f "$out/faults.json" ]; then
    mkdir -p "$(dirname "$out")"
    "$G" faults --policy "$blob" --episodes "$episodes" --seed "$seed" --shift "$shift" --out "$out" --force >"$out.log" 2>&1
  fi
  if [ ! -f "$out/eval.json" ]; then
    "$G" eval --policy "$blob" --episodes "$episodes" --seed "$seed" --shift "$shift" --json >"$out/eval.json.part" 2>/dev/null
    mv "$out/eval.json.part" "$out/eval.json"
  fi
}
export -f sweep
export G

for r in "${ROBOTS[@]}"; do
  robot=${r%|*} episodes=${r#*|}
  for s in "${SHIFTS[@]}"; do
    echo "$R/$robot/$s policies/$robot.gnrl $episodes $SEED $s"
  done
done | xargs -P 2 -L 1 bash -c 'sweep "$@"' _
echo "== done $(date -u +%H:%M:%S)"
