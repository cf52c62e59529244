#!/usr/bin/env bash
# The measured fault tables of every policy and their check on fresh seeds (issue #22):
#  1. `gnrel faults` of each blob on seeds 0.. (the table's sweep)  -> results/reports/faults/NAME
#  2. `gnrel calibrate --table` of that sweep into the blob           -> policies/ (shipped) or
#     results/reports/assess/NAME/policy.gnrl (the other seeds of each robot); the shipped
#     blobs' relevance-fallback thresholds are fitted to the *other* seeds' sweeps (--faults)
#  3. `gnrel faults` of the tabled blob on fresh seeds 1000..         -> results/reports/assess/NAME
# Resumable: a step whose product exists is skipped. Two sweeps run at a time.
# Usage: tools/reports/assess.sh [phase ...]   (phases: sweep calibrate check; default all)
set -euo pipefail
cd "$(dirname "$0")/../.."
G=${GNREL:-target/release/gnrel}
R=results/reports
FRESH=1000

# name | blob swept for the table | episodes | shipped as
POLICIES=(
  "half_cheetah|policies/half_cheetah.gnrl|10|policies/half_cheetah.gnrl"
  "half_cheetah_s2|results/runs/half-cheetah-gn-s2/policy.gnrl|10|"
  "half_cheetah_s3|results/runs/half-cheetah-gn-s3/policy.gnrl|10|"
  "half_cheetah_s4|results/runs/half-cheetah-gn-s4/policy.gnrl|10|"
  "walker2d|results/runs/walker2d-gn-s3/policy.gnrl|10|policies/walker2d.gnrl"
  "walker2d_s1|results/runs/walker2d-gn/best.gnrl|10|"
  "walker2d_s2|results/runs/walker2d-gn-s2/best.gnrl|10|"
  "walker2d_s4|results/runs/walker2d-gn-s4/best.gnrl|10|"
  "fetch_reach|policies/fetch_reach.gnrl|50|policies/fetch_reach.gnrl"
  "fetch_reach_s2|results/runs/fetch-reach-gn-s2/policy.gnrl|50|"
  "fetch_reach_s3|results/runs/fetch-reach-gn-s3/policy.gnrl|50|"
  "fetch_reach_s4|results/runs/fetch-reach-gn-s4/policy.gnrl|50|"
)

field() { echo "$1" | cut -d'|' -f"$2"; }

# One sweep, skipped when done: OUT BLOB EPISODES SEED
sweep() {
  local out=$1 blob=$2 episodes=$3 seed=$4
  if [ -f "$out/faults.json" ]; then return 0; fi
  mkdir -p "$(dirname "$out")"
  "$G" faults --policy "$blob" --episodes "$episodes" --seed "$seed" --out "$out" --force >"$out.log" 2>&1
}
export -f sweep
export G

phase_sweep() {
  for p in "${POLICIES[@]}"; do
    echo "$R/faults/$(field "$p" 1) $(field "$p" 2) $(field "$p" 3) 0"
  done | xargs -P 2 -L 1 bash -c 'sweep "$@"' _
}

# The tabled blob of a policy.
tabled() {
  local shipped
  shipped=$(field "$1" 4)
  if [ -n "$shipped" ]; then echo "$shipped"; else echo "$R/assess/$(field "$1" 1)/policy.gnrl"; fi
}

phase_calibrate() {
  for p in "${POLICIES[@]}"; do
    local name blob out robot others=()
    name=$(field "$p" 1) blob=$(field "$p" 2) out=$(tabled "$p")
    robot=${name%_s[0-9]}
    if [ -z "$(field "$p" 4)" ]; then
      [ -f "$out" ] && continue
      mkdir -p "$(dirname "$out")"
      "$G" calibrate --policy "$blob" --table "$R/faults/$name/faults.json" --out "$out" --force
    else
      # Shipped: already tabled from this very sweep? (calibrate refuses another blob's sweep.)
      if python3 -c "import json,sys; sys.exit(0 if json.load(open('${out%.gnrl}.manifest.json'))['provenance'].get('fault_table') else 1)"; then
        continue
      fi
      for q in "${POLICIES[@]}"; do
        local n
        n=$(field "$q" 1)
        if [ "$n" != "$name" ] && [ "${n%_s[0-9]}" = "$robot" ]; then others+=(--faults "$R/faults/$n/faults.json"); fi
      done
      local tmp
      tmp=$(mktemp -d)
      "$G" calibrate --policy "$blob" "${others[@]}" --table "$R/faults/$name/faults.json" --out "$tmp/p.gnrl" --json "$tmp/p.json"
      mv "$tmp/p.gnrl" "$out"
      mv "$tmp/p.manifest.json" "${out%.gnrl}.manifest.json"
      mv "$tmp/p.json" "${out%.gnrl}.json"
      rmdir "$tmp"
    fi
  done
}

phase_check() {
  for p in "${POLICIES[@]}"; do
    echo "$R/assess/$(field "$p" 1) $(tabled "$p") $(field "$p" 3) $FRESH"
  done | xargs -P 2 -L 1 bash -c 'sweep "$@"' _
}

phases=("$@")
[ ${#phases[@]} -eq 0 ] && phases=(sweep calibrate check)
for ph in "${phases[@]}"; do
  echo "== $ph $(date -u +%H:%M:%S)"
  "phase_$ph"
done
echo "== done $(date -u +%H:%M:%S)"
