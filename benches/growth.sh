#!/usr/bin/env bash
# Cost growth of the runtime (issue #15, item 5): callgrind instructions per act and per
# ε-relevance (at ε = 1e-2) against width (16–256, HalfCheetah) and against robot size (Hopper,
# HalfCheetah, Ant at width 64, and the Humanoid body tree with its 17 actions at 20 action lanes,
# beside HalfCheetah and Ant at 20 lanes), with the fitted exponent of instructions ∝ width^k.
# Usage: benches/growth.sh [ITERS]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
iters="${1:-20}"
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet -p gnrel-benches --bin instr --bin dims
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$target/release/instr" "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
per() { echo $(( ($(count "$1" "$2" "$3" "$iters" "${4:-8}") - $(count "$1" "$2" "$3" 0 "${4:-8}")) / iters )); }
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
printf "%-14s %5s %5s %12s %12s %8s\n" robot width lanes act relevance ratio
for cfg in "half-cheetah 16" "half-cheetah 32" "half-cheetah 64" "half-cheetah 128" "half-cheetah 256" "hopper 64" "ant 64" \
  "half-cheetah 64 20" "ant 64 20" "humanoid 64 20"; do
  set -- $cfg
  lanes="${3:-8}"
  a=$(per act "$1" "$2" "$lanes"); r=$(per relevance_eps "$1" "$2" "$lanes")
  printf "%-14s %5s %5s %12d %12d %8.2f\n" "$1" "$2" "$lanes" "$a" "$r" "$(awk -v a="$a" -v r="$r" 'BEGIN { print r / a }')"
  [[ $1 == half-cheetah && $lanes == 8 ]] && echo "$2 $a $r" >> "$out"
done
# Least-squares slope of log(instructions) on log(width).
awk '{ x = log($1); n++; sx += x; sxx += x * x; for (k = 2; k <= 3; k++) { y = log($k); sy[k] += y; sxy[k] += x * y } }
  END { d = n * sxx - sx * sx; printf "exponent (instructions ∝ width^k, HalfCheetah 16–256): act %.2f, relevance %.2f\n",
        (n * sxy[2] - sx * sy[2]) / d, (n * sxy[3] - sx * sy[3]) / d }' "$out"
