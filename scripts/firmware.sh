#!/usr/bin/env bash
# The microcontroller check (issue #14): builds firmware/ for thumbv7em-none-eabihf
# (Cortex-M4F) with Debian's rustc-web 1.96 and its std source (-Zbuild-std=core), runs it in
# QEMU's mps2-an386 board, and checks that
#  1. its output (every step's action, relevance matrix, absorbed relevance; every fault's
#     severity score and rank, its assessment; the detector's status of every step of four
#     passes) is byte-identical to the x86-64 runtime's on the same blobs and
#     observations (firmware/check, run on the host);
#  2. its instruction counts per call stay within 2 % of firmware/instructions.txt (the
#     committed baseline; re-baseline on purpose with `scripts/firmware.sh --rebaseline`);
# then builds the act-only check (firmware/src/bin/m0.rs) for thumbv6m-none-eabi (Cortex-M0+
# class: no FPU, 16 KiB of RAM), runs it in QEMU's microbit (Cortex-M0), checks its actions
# bit-identical to the host's and its instructions per act within 2 % of
# firmware/instructions-m0.txt.
# Prints the sizes (text, rodata, data, bss) and the boards' figures.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
./scripts/setup-firmware.sh
tc="$root/.firmware/toolchain/usr"
target=thumbv7em-none-eabihf
elf=firmware/target/$target/release/gnrel-firmware

# The Debian compiler is for this command only: set globally it would build the whole
# project. rustup's stable cargo drives it; RUSTC_BOOTSTRAP allows -Zbuild-std. The images go
# to firmware/target whatever CARGO_TARGET_DIR says (the boards run them from there).
build() { # target bin
  (cd firmware && env -u CARGO_TARGET_DIR RUSTC="$tc/bin/rustc" RUSTC_BOOTSTRAP=1 LD_LIBRARY_PATH="$tc/lib/x86_64-linux-gnu" \
    CARGO_TARGET_THUMBV7EM_NONE_EABIHF_LINKER="$tc/bin/arm-none-eabi-ld" \
    CARGO_TARGET_THUMBV6M_NONE_EABI_LINKER="$tc/bin/arm-none-eabi-ld" \
    cargo +stable build --release --quiet -Zbuild-std=core --target "$1" --bin "$2")
}
build $target gnrel-firmware

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
timeout 300 qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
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

# Compares counts ("name n1 n2 …") with a baseline file of the same columns, 2 % each way;
# with --rebaseline, writes the baseline instead.
check_counts() { # baseline header counts-file
  if [[ "${REBASELINE:-}" == 1 ]]; then
    { echo "$2"; cat "$3"; } > "$1"
    echo "firmware: new baseline written to $1"
    return 0
  fi
  awk -v tol=0.02 'NR == FNR { if ($1 !~ /^#/) base[$1] = $0; next }
    { if (!($1 in base)) { print "firmware: no baseline for " $1 > "/dev/stderr"; bad = 1; next }
      n = split(base[$1], b, " ");
      for (k = 2; k <= NF; k++) { d = ($k - b[k]) / b[k];
        if (d > tol || d < -tol) { printf "firmware: %s column %d: %d instructions vs baseline %d (%+.1f %%, tolerance 2 %%)\n", $1, k, $k, b[k], 100 * d > "/dev/stderr"; bad = 1 } } }
    END { exit bad }' "$1" "$3"
  echo "firmware: instruction counts within 2 % of $1"
}
[[ "${1:-}" == "--rebaseline" ]] && REBASELINE=1
grep '^board ' "$out/board.txt" | awk '{print $2, $5, $7, $9, $11, $13}' > "$out/counts.txt"
check_counts firmware/instructions.txt "# policy act relevance accumulate_severity assess detect — Thumb-2 instructions per call (scripts/firmware.sh)" "$out/counts.txt"

# The act-only check on a Cortex-M0 (thumbv6m-none-eabi, QEMU microbit: 256 KiB flash, 16 KiB RAM).
m0=thumbv6m-none-eabi
build $m0 m0
m0elf=firmware/target/$m0/release/m0
timeout 120 qemu-system-arm -M microbit -nographic -monitor none -serial none \
  -semihosting-config enable=on,target=native -icount shift=0 -kernel "$m0elf" > "$out/m0.txt"
cargo run --release --quiet -p gnrel-firmware-check --bin host -- --act-only > "$out/m0-host.txt"
grep -v '^board ' "$out/m0.txt" > "$out/m0-check.txt"
if ! cmp -s "$out/m0-host.txt" "$out/m0-check.txt"; then
  echo "firmware: the Cortex-M0 actions differ from the x86-64 runtime's:" >&2
  diff "$out/m0-host.txt" "$out/m0-check.txt" | head -20 >&2
  exit 1
fi
echo "firmware: $(grep -c '^t ' "$out/m0-host.txt") act-only steps of $(grep -c '^policy ' "$out/m0-host.txt") policies bit-identical on thumbv6m-none-eabi (QEMU microbit, Cortex-M0) and x86-64"
"$tc/bin/arm-none-eabi-size" -A "$m0elf" | awk '$1 ~ /^\.(text|rodata|data|bss|vector_table)$/ {printf "  %-14s %8d bytes\n", $1, $2}'
grep '^board ' "$out/m0.txt" | sed 's/^board /  /'
grep '^board ' "$out/m0.txt" | awk '{print $2, $5}' > "$out/m0-counts.txt"
check_counts firmware/instructions-m0.txt "# policy act — Thumb (ARMv6-M) instructions per call on the Cortex-M0 (scripts/firmware.sh)" "$out/m0-counts.txt"
