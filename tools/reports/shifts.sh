#!/usr/bin/env bash
# Domain-shift sweeps of the shipped, tabled blobs (issue #22): every fault of every shipped
# policy on a changed robot, on fresh seeds (2000..), so that what the fault table (measured on
# the robot as built, seeds 0..) gets wrong under each shift can be measured
# (`python3 tools/reports/shifts.py` tabulates the candidates).
#   results/reports/shifts/ROBOT/SHIFT/   one `gnrel faults --shift SHIFT` report each
# Resumable (a report that exists is skipped); two sweeps at a time.
set -euo pipefail
cd "$(dirname "$0")/../.."
G=${GNREL:-target/release/gnrel}
R=results/reports/shifts
SEED=2000
SHIFTS=(mass=1.25 friction=0.7 actuator=0.8 damping=2 obs-noise=0.1 obs-delay random=1 random=2)
ROBOTS=("half_cheetah|10" "walker2d|10" "fetch_reach|50")

sweep() {
  local out=$1 blob=$2 episodes=$3 seed=$4 shift=$5
  if [ -f "$out/faults.json" ]; then return 0; fi
  mkdir -p "$(dirname "$out")"
  "$G" faults --policy "$blob" --episodes "$episodes" --seed "$seed" --shift "$shift" --out "$out" --force >"$out.log" 2>&1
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
