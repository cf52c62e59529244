#!/usr/bin/env bash
# Instruction-count guard on x86-64 (issue #15): load, act and relevance (ε at the blob's own ε,
# and z⁺), one fault assessment and one detector step of the shipped policies, per call, on the
# portable (SSE2) build, and act and ε-relevance on the AVX2 build where the CPU has it (`@avx2`),
# by callgrind (Ir(ITERS) − Ir(0), divided by ITERS;
# deterministic for a given binary). Fails if any count moves more than 2 % from
# benches/instructions-baseline.txt; `benches/guard.sh --rebaseline` rewrites the baseline on
# purpose (commit it with the change that moved the counts, and say why).
# Relevance at act's observation: the act before the counted loop sets the workspace, so
# relevance_* counts relevance alone (on the first recorded observation).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
iters=32
target="${CARGO_TARGET_DIR:-target}"
if ! command -v valgrind >/dev/null 2>&1; then
  echo "guard: installing valgrind" >&2
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null)
fi
cargo build --release --quiet -p gnrel-benches --bin instr_shipped
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$target/release/instr_shipped" "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
for policy in half_cheetah walker2d; do
  for op in load act relevance_eps relevance_zplus assess detect; do
    per=$(( ($(count "$op" "$policy" "$iters") - $(count "$op" "$policy" 0)) / iters ))
    echo "$policy $op $per" >> "$out"
  done
  # The AVX2 build of act and the ε-relevance (gnrel_runtime::cpu), on a CPU that has it: its
  # rows are checked when they are measured.
  if "$target/release/instr_shipped" act "$policy" 1 avx2 >/dev/null 2>&1; then
    for op in act relevance_eps; do
      per=$(( ($(count "$op" "$policy" "$iters" avx2) - $(count "$op" "$policy" 0 avx2)) / iters ))
      echo "$policy $op@avx2 $per" >> "$out"
    done
  fi
done
baseline=benches/instructions-baseline.txt
if [[ "${1:-}" == "--rebaseline" ]]; then
  { echo "# policy op x86-64 instructions per call (benches/guard.sh; default target, release)"; cat "$out"; } > $baseline
  cat "$out"
  echo "guard: new baseline written to $baseline"
  exit 0
fi
awk -v tol=0.02 'NR == FNR { if ($1 !~ /^#/) base[$1 " " $2] = $3; next }
  { k = $1 " " $2; b = base[k]; if (b == "") { print "guard: no baseline for " k > "/dev/stderr"; bad = 1; next }
    d = ($3 - b) / b; printf "  %-28s %10d  (baseline %d, %+.2f %%)\n", k, $3, b, 100 * d
    if (d > tol || d < -tol) { print "guard: " k " moved more than 2 %" > "/dev/stderr"; bad = 1 } }
  END { exit bad }' $baseline "$out"
echo "guard: x86-64 instruction counts within 2 % of $baseline"
