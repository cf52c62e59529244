#!/usr/bin/env bash
# Environment steps/s, Rust vs gymnasium (gymnasium-robotics for FetchReach-v4), random
# actions, interleaved in one run (3 rounds each) so that machine drift hits both alike; the
# joint-space FetchReachJoints-v0 (gnrel's own, no gymnasium counterpart) alongside.
# Usage: benches/env_sps.sh [STEPS]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
steps="${1:-20000}"
./scripts/setup.sh
cargo build --release --quiet -p gnrel-benches --bin env_sps
for round in 1 2 3; do
  for env in HalfCheetah-v5 Walker2d-v5 FetchReach-v4; do
    ./target/release/env_sps "$env" "$steps" 2>/dev/null
    .venv/bin/python benches/python/gym_sps.py "$env" "$steps" 2>/dev/null
  done
  ./target/release/env_sps FetchReachJoints-v0 "$steps" 2>/dev/null
done
