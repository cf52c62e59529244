#!/usr/bin/env bash
# nalgebra's no_std gemv against the runtime's hand kernel, in instructions per call
# (callgrind: Ir(ITERS) - Ir(0), divided by ITERS), on the layer shapes of the shipped
# HalfCheetah policy (width 32) and of width 64, with dense inputs and with every 2nd input
# zero (ReLU outputs). Usage: benches/nalgebra.sh [ITERS]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
iters="${1:-2000}"
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet -p gnrel-benches --bin gemv
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$target/release/gemv" "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
printf "%-9s %-9s %12s %12s %8s\n" "rows×cols" "zeros" "hand" "nalgebra" "ratio"
for shape in "96 32" "32 32" "64 32" "96 6" "192 64" "64 64"; do
  set -- $shape
  for zeros in 0 2; do
    h=$(( ($(count hand "$1" "$2" "$zeros" "$iters") - $(count hand "$1" "$2" "$zeros" 0)) / iters ))
    n=$(( ($(count nalgebra "$1" "$2" "$zeros" "$iters") - $(count nalgebra "$1" "$2" "$zeros" 0)) / iters ))
    label=$([[ $zeros == 0 ]] && echo dense || echo "every 2nd")
    printf "%-9s %-9s %12d %12d %8s\n" "$1×$2" "$label" "$h" "$n" "$(awk -v a="$n" -v b="$h" 'BEGIN { printf "%.2f", a / b }')"
  done
done
