#!/usr/bin/env bash
# Tables that settle their levels, on the crawler (its nominal episodes fall 3 times in 10, so
# ten episodes per fault leave many levels undecided):
#   results/reports/settle/crawler-table/   `gnrel faults --settle 40` of the shipped blob, seeds 0..
#   results/reports/settle/crawler.gnrl     the shipped blob with that sweep as its table
#   results/reports/settle/crawler-fresh/   a settled sweep of that blob on fresh seeds 1000..
# `python3 tools/reports/settle.py` compares the shipped (10-episode) table and the settled one
# with the fresh levels. Resumable: a step whose product exists is skipped.
set -euo pipefail
cd "$(dirname "$0")/../.."
G=${GNREL:-target/release/gnrel}
R=results/reports/settle
ROBOT=examples/robots/crawler/crawler.toml
mkdir -p "$R"
if [ ! -f "$R/crawler-table/faults.json" ]; then
  "$G" --robot "$ROBOT" faults --policy policies/crawler.gnrl --episodes 10 --seed 0 --settle 40 --out "$R/crawler-table" --force >"$R/crawler-table.log" 2>&1
fi
if [ ! -f "$R/crawler.gnrl" ]; then
  "$G" --robot "$ROBOT" calibrate --policy policies/crawler.gnrl --table "$R/crawler-table/faults.json" --out "$R/crawler.gnrl" >"$R/crawler-calibrate.log" 2>&1
fi
if [ ! -f "$R/crawler-fresh/faults.json" ]; then
  "$G" --robot "$ROBOT" faults --policy "$R/crawler.gnrl" --episodes 10 --seed 1000 --settle 40 --out "$R/crawler-fresh" --force >"$R/crawler-fresh.log" 2>&1
fi
echo "== done $(date -u +%H:%M:%S)"
