#!/usr/bin/env bash
# The host's capacity sets side by side (benches/src/bin/instr_host.rs): x86-64 instructions per
# act and per ε-relevance of a randomly initialised width-32 GN, HalfCheetah and Go1, at the
# capacities before Menagerie's robots (`before`, <32, 32, 256, 16, 8>), today's host
# (`host`, <64, 64, 256, 32, 32>, relevance in 8 lanes) and today's without lane groups
# (`host-wide`, 32 lanes). Callgrind: Ir(ITERS) − Ir(0), divided by ITERS.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
iters=32
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet -p gnrel-benches --bin instr_host
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$target/release/instr_host" "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
printf '%-14s %-14s %12s %12s %12s\n' robot op before host host-wide
for robot in half-cheetah examples/robots/menagerie/go1-home.toml; do
  for op in act relevance_eps; do
    line="$(basename "$robot" .toml) $op"
    for set in before host host-wide; do
      if [[ $set == before && $robot == *go1* ]]; then line+=" -"; continue; fi
      per=$(( ($(count "$op" "$set" "$robot" "$iters") - $(count "$op" "$set" "$robot" 0)) / iters ))
      line+=" $per"
    done
    printf '%-14s %-14s %12s %12s %12s\n' $line
  done
done
