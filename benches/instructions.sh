#!/usr/bin/env bash
# Deterministic instruction counts of the runtime (callgrind), per call:
#   Ir(op, ITERS) - Ir(op, 0), divided by ITERS, so set-up cost cancels.
# Prints a table with the dense FLOPs of each call from the shapes and FLOP per instruction.
# Usage: benches/instructions.sh [ITERS]   (RUSTFLAGS="-C target-cpu=native" to compare)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
iters="${1:-200}"
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet -p gnrel-benches --bin instr --bin dims
count() { # op robot width iters -> Ir
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$target/release/instr" "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
printf "%-14s %5s %-16s %12s %12s %10s\n" robot width op instr/call flop/call flop/instr
for cfg in "half-cheetah 32" "half-cheetah 64" "half-cheetah 128" "walker2d 64"; do
  set -- $cfg
  dims="$("$target/release/dims" "$1" "$2" 2>/dev/null)"
  act_flop=$(sed -n 's/.*act_flop=\([0-9]*\).*/\1/p' <<<"$dims")
  rel_flop=$(sed -n 's/.*relevance_flop=\([0-9]*\).*/\1/p' <<<"$dims")
  for op in load act relevance_eps relevance_zplus; do
    base=$(count "$op" "$1" "$2" 0)
    full=$(count "$op" "$1" "$2" "$iters")
    per=$(( (full - base) / iters ))
    case $op in act) flop=$act_flop ;; relevance_*) flop=$rel_flop ;; *) flop=0 ;; esac
    ratio=$(awk -v f="$flop" -v i="$per" 'BEGIN { if (f > 0) printf "%.2f", f / i; else print "-" }')
    printf "%-14s %5s %-16s %12d %12s %10s\n" "$1" "$2" "$op" "$per" "$flop" "$ratio"
  done
done
