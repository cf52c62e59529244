#!/usr/bin/env bash
# The main job on a fresh machine: set-up (first use only), build, and run `gnrel demo` on
# the shipped default (HalfCheetah-v5). Extra arguments go to `gnrel demo`. The script
# replaces its own heatmap PNG on every run (`--force`); `gnrel demo` alone refuses to.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
./scripts/setup.sh
cargo build --release --quiet --bin gnrel
case " $* " in
  *" --force "*) ;;
  *) set -- --force "$@" ;;
esac
exec ./target/release/gnrel demo "$@"
