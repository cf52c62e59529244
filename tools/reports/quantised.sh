#!/usr/bin/env bash
# The quantised twins of the shipped policies, measured: for each policy
# NAME, re-derives policies/NAME.{f16,int8}.gnrl from policies/NAME.gnrl (checked byte for byte
# against the committed twins), sweeps every fault on the f32 blob and on each twin with
# `gnrel faults` (seeds 0-4, 5 episodes, or EPISODES=K: the same conditions for all three), and compares each
# twin with its source (`gnrel compare`: actions and relevance on the same inputs, both closed
# loops, the sweeps' levels), into results/reports/quantised/NAME-TYPE/. Finished sweeps are not
# redone (delete a directory to redo it). Prints the table of benches/README.md.
# Usage: tools/reports/quantised.sh [NAME ...]   (default: every shipped policy)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
[[ -n ${GNREL:-} ]] || cargo build --release --quiet --bin gnrel
bin=${GNREL:-target/release/gnrel}
out=results/reports/quantised
names=("$@")
[[ ${#names[@]} -eq 0 ]] && names=(half_cheetah walker2d fetch_reach crawler ant)
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for n in "${names[@]}"; do
  robot=()
  [[ $n == crawler ]] && robot=(--robot examples/robots/crawler/crawler.toml)
  [[ $n == go1 ]] && robot=(--robot examples/robots/menagerie/go1-walk.toml)
  [[ $n == panda ]] && robot=(--robot examples/robots/menagerie/panda.toml)
  for t in f16 int8; do
    "$bin" "${robot[@]}" export "policies/$n.gnrl" --weights $t --out "$tmp/$n.$t.gnrl" --eval-episodes 1 > /dev/null 2>&1
    cmp -s "$tmp/$n.$t.gnrl" "policies/$n.$t.gnrl" || { echo "quantised: policies/$n.$t.gnrl is not what export writes" >&2; exit 1; }
  done
  for t in f32 f16 int8; do
    p=policies/$n.gnrl
    [[ $t != f32 ]] && p=policies/$n.$t.gnrl
    [[ -f $out/$n-$t/faults.json ]] || "$bin" "${robot[@]}" faults --policy "$p" --episodes "${EPISODES:-5}" --out "$out/$n-$t" --force 2>/dev/null | tail -1
  done
  for t in f16 int8; do
    "$bin" "${robot[@]}" compare "policies/$n.gnrl" "policies/$n.$t.gnrl" --episodes 10 --out "$out/$n-$t" --force \
      --faults "$out/$n-f32/faults.json" "$out/$n-$t/faults.json" 2>/dev/null | grep -v '^report'
  done
done
python3 - "$out" "${names[@]}" <<'PY'
import json, sys
out, names = sys.argv[1], sys.argv[2:]
print("| policy | weights | blob bytes | |Δa| RMS / max | relevance Δ RMS | top component | return (f32 → twin) | relevance τ | levels kept |")
print("|---|---|---|---|---|---|---|---|---|")
for n in names:
    for t in ("f16", "int8"):
        r = json.load(open(f"{out}/{n}-{t}/compare.json"))
        i, f = r["inputs"], r["faults"]
        print(f"| {n} | {t} | {r['other']['bytes']:,} of {r['base']['bytes']:,} | {i['action_rms']:.1e} / {i['action_max_abs']:.2f} "
              f"| {i['relevance_rms_rel']:.2f} | {100*i['top_component_same']:.1f} % | {r['base']['return_mean']:.1f} → {r['other']['return_mean']:.1f} ({100*r['return_change']:+.1f} %) "
              f"| {f['relevance_tau']:.3f} | {100*f['relevance_levels_same']:.1f} % ({f['faults']}) |")
PY
