#!/usr/bin/env bash
# The whole test suite on a fresh machine: set-up (first use only), the format check, the
# workspace's tests (unit, integration with MuJoCo and gymnasium, property and fuzz tests,
# doc tests), the no_std proof binary (built with no allocator and panic = "abort", then run),
# the module-circle check of every crate, the microcontroller check (scripts/firmware.sh: Cortex-M4F firmware and the Cortex-M0
# act-only check in QEMU against the host, with their instruction-count guards), and clippy.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
./scripts/setup.sh --with-ray

echo "== cargo fmt --check (style: rustfmt.toml)"
cargo fmt --all --check
cargo fmt --check --manifest-path runtime/nostd-proof/Cargo.toml
cargo fmt --check --manifest-path firmware/Cargo.toml
echo "== no module circle in any crate (tools/house/module_circles.py)"
python3 tools/house/module_circles.py
echo "== cargo build (binaries the CLI tests run)"
cargo build --workspace --bins --release --quiet
echo "== cargo test (workspace)"
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
cargo test --workspace --release 2>&1 | tee "$log"
echo "== no_std proof binary (no std, no alloc, panic = abort)"
cargo build --release --quiet --manifest-path runtime/nostd-proof/Cargo.toml
./runtime/nostd-proof/target/release/gnrel-nostd-proof
echo "== x86-64 instruction-count guard (load, act, relevance of the shipped policies)"
./benches/guard.sh
echo "== microcontroller: Cortex-M4F firmware and the Cortex-M0 act-only check in QEMU, bit-identical to x86-64, instruction-count guards"
./scripts/firmware.sh
echo "== clippy"
cargo clippy --workspace --all-targets --quiet -- -D warnings
passed=$(sed -n 's/^test result: ok\. \([0-9]*\) passed.*/\1/p' "$log" | awk '{s += $1} END {print s + 0}')
echo "all tests passed (workspace tests, no_std proof binary, clippy)"
echo "test: ${passed} passed, 0 failed"
