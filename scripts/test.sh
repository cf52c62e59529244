#!/usr/bin/env bash
# The whole test suite on a fresh machine: set-up (first use only), the workspace's tests
# (unit, integration with MuJoCo and gymnasium, property and fuzz tests, doc tests), clippy,
# and the no_std proof binary (built with no allocator and panic = "abort", then run).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
./scripts/setup.sh

echo "== cargo build (binaries the CLI tests run)"
cargo build --workspace --bins --release --quiet
echo "== cargo test (workspace)"
cargo test --workspace --release
echo "== no_std proof binary (no std, no alloc, panic = abort)"
cargo build --release --quiet --manifest-path runtime/nostd-proof/Cargo.toml
./runtime/nostd-proof/target/release/gnrel-nostd-proof
echo "== clippy"
cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "all tests passed"
