#!/usr/bin/env bash
# Everything a shipped policy of a robot file has, from its exported blob: the fault-table sweep,
# the blob with its measured table and detector profile, the assessment on fresh seeds, the
# detection sweep, the explanation, and its f16 and int8 twins with their error tables. Run after
# scripts/setup.sh and `cargo build --release`, from the repository's root:
#
#   tools/reports/shipped.sh NAME ROBOT_FILE EXPORTED_BLOB EPISODES DETECT_EPISODES [THREADS [ASSESS_EPISODES]]
#   tools/reports/shipped.sh go1 examples/robots/menagerie/go1-walk.toml results/runs/go1-walk/go1.gnrl 5 2
#
# EXPORTED_BLOB is the blob `gnrel export` wrote (no table, no profile); policies/NAME.gnrl
# becomes the tabled, profiled one (`gnrel calibrate --table … --detector`). Every product goes to
# results/reports/{faults,assess,detect,explain,quantised}/NAME*, each command's output to
# NAME.log beside it. Seeds: the table's sweep 0…, the assessment's 1000…, the detector's fit
# 5,000,000… (gnrel's default), the detection sweep 0…: a table is never checked on its own seeds.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
name=$1 robot=$2 exported=$3 episodes=$4 detect_episodes=$5 threads=${6:-2} assess_episodes=${7:-$4}
# STEPS: the steps to run (default all: 1-6), e.g. STEPS="2 3 4 5 6" after a finished sweep.
steps=${STEPS:-1 2 3 4 5 6}
want() { [[ " $steps " == *" $1 "* ]]; }
g="${GNREL:-target/release/gnrel} --robot $robot"
blob=policies/$name.gnrl
r=results/reports
run() {
  local log=$1
  shift
  echo "== $*" | tee "$log"
  "$@" >> "$log" 2>&1
}
# 1. The fault table's sweep: every fault in every mode its actuators have, from the first step.
want 1 && run $r/faults/$name.log $g faults --policy "$exported" --episodes "$episodes" --seed 0 --threads "$threads" --out $r/faults/$name --force
# 2. The shipped blob: its measured table and a detector profile fitted on nominal episodes.
want 2 && run $r/faults/$name-calibrate.log $g calibrate --policy "$exported" --table $r/faults/$name/faults.json --detector \
  --out "$blob" --json policies/$name.json --force
# 3. The assessment on fresh seeds (the table's own episodes are seeds 0…).
want 3 && run $r/assess/$name.log $g faults --policy "$blob" --episodes "$assess_episodes" --seed 1000 --threads "$threads" --out $r/assess/$name --force
# 4. Detection: every fault at onsets over the episode, nominal episodes as built and under the
#    benign shifts.
want 4 && run $r/detect/$name.log $g detect --policy "$blob" --episodes "$detect_episodes" --seed 0 --threads "$threads" --out $r/detect/$name --force
# 5. The explanation over fresh episodes (it carries the assessment).
want 5 && run $r/explain/$name.log $g explain --policy "$blob" --episodes 10 --seed 0 --out $r/explain/$name --force
# 6. The twins and their error tables against the f32 blob (tools/reports/quantised.sh: the
#    twins' sweeps, then `gnrel compare` with them).
want 6 && for t in f16 int8; do
  run $r/quantised/$name-$t-export.log $g export "$blob" --weights $t --out policies/$name.$t.gnrl --force
done
want 6 && GNREL=${GNREL:-} EPISODES=${QUANT_EPISODES:-5} tools/reports/quantised.sh "$name" > $r/quantised/$name.log 2>&1
echo "done: $name"
