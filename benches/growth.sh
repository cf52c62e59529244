#!/usr/bin/env bash
# Cost growth of the runtime (issue #15, item 5): callgrind instructions per act and per
# ε-relevance (at ε = 1e-2) against width (16–256, HalfCheetah) and against robot size (Hopper,
# HalfCheetah, Ant at width 64, and the Humanoid body tree with its 17 actions at 20 action lanes,
# beside HalfCheetah and Ant at 20 lanes), with the fitted exponent of instructions ∝ width^k;
# then the shipped robots' act, relevance, assess and detect on x86-64 and the Cortex-M4F against
# their bodies and actuators.
# Usage: benches/growth.sh [ITERS]     (benches/growth.sh --shipped: the shipped robots' table alone)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
shipped_only=""
if [[ ${1:-} == --shipped ]]; then shipped_only=1; shift; fi
iters="${1:-20}"
target="${CARGO_TARGET_DIR:-target}"
out="$(mktemp)"
if [[ -z $shipped_only ]]; then
cargo build --release --quiet -p gnrel-benches --bin instr --bin dims
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$target/release/instr" "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
per() { echo $(( ($(count "$1" "$2" "$3" "$iters" "${4:-8}") - $(count "$1" "$2" "$3" 0 "${4:-8}")) / iters )); }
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
fi

# The shipped robots (issue #40, item 5): act, ε-relevance, one assess query and one detector step
# per call of every shipped f32 policy at the firmware check's capacities for its robot, on x86-64
# (callgrind, the portable build) and on the Cortex-M4F (firmware/instructions.txt, the counts
# scripts/firmware.sh checks), beside the robot's size — then each cost's fitted exponents against
# bodies (graph nodes) and actuators together.
cargo build --release --quiet -p gnrel-benches --bin instr_shipped
countp() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$target/release/instr_shipped" "$@" 2>&1 >/dev/null |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
pers() { echo $(( ($(countp "$1" "$2" 32) - $(countp "$1" "$2" 0)) / 32 )); }
shipped="$(mktemp)"
trap 'rm -f "$out" "$shipped"' EXIT
printf "\n%-13s %6s %6s %9s %5s %10s %10s %7s %8s | %10s %10s %7s %8s\n" policy bodies edges actuators obs \
  act relevance assess detect "M4F act" relevance assess detect
for p in half_cheetah walker2d panda ant fetch_reach go1; do
  read -r nodes edges actions obs _ < <("$target/release/instr_shipped" dims "$p" 0 | head -1)
  a=$(pers act "$p"); r=$(pers relevance_eps "$p"); s=$(pers assess "$p"); d=$(pers detect "$p")
  read -r ma mr ms md < <(awk -v p="$p" '$1 == p { print $2, $3, $5, $6 }' firmware/instructions.txt)
  printf "%-13s %6d %6d %9d %5d %10d %10d %7d %8d | %10d %10d %7d %8d\n" "$p" "$nodes" "$edges" "$actions" "$obs" \
    "$a" "$r" "$s" "$d" "$ma" "$mr" "$ms" "$md" | tee -a "$shipped"
done
python3 - "$shipped" <<'PY'
import math, sys
rows = [l.replace("|", " ").split() for l in open(sys.argv[1])]
names = ["act", "relevance", "assess", "detect", "M4F act", "M4F relevance", "M4F assess", "M4F detect"]
# act, relevance, assess: log(cost) = c + b log(bodies) + k log(actuators); detect (a linear
# predictor over the observation and the command): log(cost) = c + k log(observation features).
# Least squares (normal equations).
BA = [[1.0, math.log(float(r[1])), math.log(float(r[3]))] for r in rows]
OB = [[1.0, math.log(float(r[4]))] for r in rows]
def solve(A, y):
    n = len(A)
    M = [A[i][:] + [y[i]] for i in range(n)]
    for i in range(n):
        p = max(range(i, n), key=lambda k: abs(M[k][i])); M[i], M[p] = M[p], M[i]
        for k in range(n):
            if k != i:
                f = M[k][i] / M[i][i]; M[k] = [a - f * b for a, b in zip(M[k], M[i])]
    return [M[i][n] / M[i][i] for i in range(n)]
def fit(X, y):
    n = len(X[0])
    return solve([[sum(x[a] * x[b] for x in X) for b in range(n)] for a in range(n)], [sum(x[a] * v for x, v in zip(X, y)) for a in range(n)])
for j, name in enumerate(names):
    y = [math.log(float(r[5 + j])) for r in rows]
    if name.endswith("detect"):
        print(f"{name:>14}: ∝ observation features^{fit(OB, y)[1]:.2f}")
    else:
        _, b, k = fit(BA, y)
        print(f"{name:>14}: ∝ bodies^{b:.2f} × actuators^{k:.2f}")
PY
