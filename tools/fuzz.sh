#!/usr/bin/env bash
# The structured fuzz suite (tests/tests/suite/fuzz.rs) with as many cases as asked:
#   tools/fuzz.sh --cases 20000        # default 1200, as the test command runs it
# Every format gnrel reads, mutated, fed to the command that reads it; the promise checked is
# exit 0 or 2, no signal, no hang, no temporary or half product left.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cases=1200
while [ $# -gt 0 ]; do
  case "$1" in
    --cases) cases="$2"; shift 2 ;;
    *) echo "usage: tools/fuzz.sh [--cases N]" >&2; exit 2 ;;
  esac
done
./scripts/setup.sh
cargo build --workspace --bins --release --quiet
GNREL_FUZZ_CASES="$cases" cargo test --release -p gnrel-tests --test suite fuzz:: -- --nocapture
