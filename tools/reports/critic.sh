#!/usr/bin/env bash
# The training runs' critics as a fault-cost predictor (docs/faults.md, "The critics' value
# loss"): every policy whose run's final checkpoint is kept (results/runs/*/checkpoint.bin, local only:
# checkpoints are run state and stay out of git), swept in every fault mode with
# `gnrel faults --critic`, into results/reports/critic/NAME. The swept blob is each run's final
# policy.gnrl, the actor its checkpoint holds (the report's critic.actor_gap says so) — for
# Walker2d not the best periodic actor the other Walker2d sweeps use. Then
# `python3 tools/reports/seeds.py results/reports/critic` tabulates every predictor per robot.
#   cargo build --release && tools/reports/critic.sh       # ~20 min on one core
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
gnrel=target/release/gnrel
sweep() { # NAME RUN EPISODES
  "$gnrel" faults --policy "results/runs/$2/policy.gnrl" --critic "results/runs/$2/checkpoint.bin" --episodes "$3" --seed 0 \
    --out "results/reports/critic/$1" --force > "results/reports/critic/$1.log" 2>&1
  tail -4 "results/reports/critic/$1.log" | head -3
}
mkdir -p results/reports/critic
for s in 2 3 4; do sweep "half_cheetah_s$s" "half-cheetah-gn-s$s" 10; done
for s in 2 3 4; do sweep "walker2d_s$s" "walker2d-gn-s$s" 10; done
sweep fetch_reach fetch-reach-gn 100
for s in 2 3 4; do sweep "fetch_reach_s$s" "fetch-reach-gn-s$s" 100; done
