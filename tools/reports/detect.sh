#!/usr/bin/env bash
# Detection sweeps (issue #25): `gnrel detect` on every shipped blob (the blob's own detector
# profile) and on the population blobs of results/reports/assess (a profile fitted from the
# same fixed seeds, FIT_SEED); the detector's constants were chosen on half_cheetah_s2 alone.
#   results/reports/detect/NAME/   detect.json, confusion.csv, confusion.png, and NAME.log
# Usage: tools/reports/detect.sh [EPISODES]   (default 8; resumable: finished reports are kept)
set -euo pipefail
cd "$(dirname "$0")/../.."
G=${GNREL:-target/release/gnrel}
EPISODES=${1:-8}
R=results/reports/detect
mkdir -p "$R"
run() {
  local name=$1 blob=$2
  if [ -f "$R/$name/detect.json" ]; then echo "== $name: kept"; return; fi
  echo "== $name $(date -u +%H:%M:%S)"
  "$G" detect --policy "$blob" --episodes "$EPISODES" --seed 0 --threads 2 --out "$R/$name" --force >"$R/$name.log" 2>&1
}
for r in half_cheetah walker2d fetch_reach; do run "$r" "policies/$r.gnrl"; done
for b in results/reports/assess/*_s[0-9]/policy.gnrl; do
  n=$(basename "$(dirname "$b")"); run "$n" "$b"
done
echo "== done $(date -u +%H:%M:%S)"
