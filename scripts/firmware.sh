#!/usr/bin/env bash
# The microcontroller check (issue #14): builds firmware/ for thumbv7em-none-eabihf
# (Cortex-M4F) with Debian's rustc-web 1.96 and its std source (-Zbuild-std=core), runs it in
# QEMU's mps2-an386 board, and checks that
#  1. its output (every step's action, relevance matrix, absorbed relevance; every fault's
#     severity score and rank, its assessment; the detector's status of every step of four
#     passes) is byte-identical to the x86-64 runtime's on the same blobs and
#     observations (firmware/check, run on the host);
#  2. its instruction counts per call stay within 2 % of firmware/instructions.txt (the
#     committed baseline; re-baseline on purpose with `scripts/firmware.sh --rebaseline`).
# Prints the sizes (text, rodata, data, bss) and the board's figures.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
./scripts/setup-firmware.sh
tc="$root/.firmware/toolchain/usr"
target=thumbv7em-none-eabihf
elf=firmware/target/$target/release/gnrel-firmware

# The Debian compiler is for this command only: set globally it would build the whole
# project. rustup's stable cargo drives it; RUSTC_BOOTSTRAP allows -Zbuild-std.
(cd firmware && RUSTC="$tc/bin/rustc" RUSTC_BOOTSTRAP=1 LD_LIBRARY_PATH="$tc/lib/x86_64-linux-gnu" \
  CARGO_TARGET_THUMBV7EM_NONE_EABIHF_LINKER="$tc/bin/arm-none-eabi-ld" \
  cargo +stable build --release --quiet -Zbuild-std=core --target $target)

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
timeout 120 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
  -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf" > "$out/board.txt"
cargo run --release --quiet -p gnrel-firmware-check --bin host > "$out/host.txt"
grep -v '^board ' "$out/board.txt" > "$out/board-check.txt"
if ! cmp -s "$out/host.txt" "$out/board-check.txt"; then
  echo "firmware: the Cortex-M4F output differs from the x86-64 runtime's:" >&2
  diff "$out/host.txt" "$out/board-check.txt" | head -20 >&2
  exit 1
fi
echo "firmware: $(grep -c '^t ' "$out/host.txt") steps of $(grep -c '^policy ' "$out/host.txt") policies bit-identical on thumbv7em-none-eabihf (QEMU mps2-an386) and x86-64"
"$tc/bin/arm-none-eabi-size" -A "$elf" | awk '$1 ~ /^\.(text|rodata|data|bss|vector_table)$/ {printf "  %-14s %8d bytes\n", $1, $2}'
grep '^board ' "$out/board.txt" | sed 's/^board /  /'

baseline=firmware/instructions.txt
grep '^board ' "$out/board.txt" | awk '{print $2, $5, $7, $9, $11, $13}' > "$out/counts.txt"
if [[ "${1:-}" == "--rebaseline" ]]; then
  { echo "# policy act relevance accumulate_severity assess detect — Thumb-2 instructions per call (scripts/firmware.sh)"; cat "$out/counts.txt"; } > $baseline
  echo "firmware: new baseline written to $baseline"
  exit 0
fi
awk -v tol=0.02 'NR == FNR { if ($1 !~ /^#/) { a[$1] = $2; r[$1] = $3; s[$1] = $4; q[$1] = $5; x[$1] = $6 } next }
  { for (k = 2; k <= 6; k++) { base = (k == 2 ? a[$1] : k == 3 ? r[$1] : k == 4 ? s[$1] : k == 5 ? q[$1] : x[$1]);
      if (base == "") { print "firmware: no baseline for " $1 > "/dev/stderr"; bad = 1; continue }
      d = ($k - base) / base; if (d > tol || d < -tol) { printf "firmware: %s instructions %d vs baseline %d (%+.1f %%, tolerance 2 %%)\n", $1, $k, base, 100 * d > "/dev/stderr"; bad = 1 } } }
  END { exit bad }' $baseline "$out/counts.txt"
echo "firmware: instruction counts within 2 % of $baseline"
