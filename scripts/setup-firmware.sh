#!/usr/bin/env bash
# One-time, idempotent set-up of the microcontroller check (issue #14), from Debian's
# registry only (no toolchain download):
#
#  * .firmware/toolchain/   Debian bookworm's rustc-web 1.96 with its std source (rust-web-src,
#                           only library/ kept), libstd-rust-web, libllvm22 and the ARM binutils,
#                           unpacked with `dpkg -x` (nothing installed into the system's
#                           compiler; rust-web-src conflicts with rustup only as a package)
#  * qemu-system-arm        from bookworm-backports (the version of the image's qemu-utils;
#                           bookworm's 7.2 would remove it), through the project's own file
#                           /etc/apt/sources.list.d/gnrel-bookworm-backports.sources
#
# Prints the environment the firmware build needs; `scripts/firmware.sh` sources it.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
dir=.firmware/toolchain
# Pinned: the compiler decides the instruction counts the guard checks.
pkgs=(rustc-web=1.96.0+dfsg1-1~deb12u2 rust-web-src=1.96.0+dfsg1-1~deb12u2 libstd-rust-web-dev=1.96.0+dfsg1-1~deb12u2
  libstd-rust-web-1.96=1.96.0+dfsg1-1~deb12u2 libllvm22=1:22.1.8-1~deb12u1 binutils-arm-none-eabi=2.40-2+18+b1)
qemu=qemu-system-arm=1:10.0.2+ds-2+deb13u1~bpo12+1
want="$(printf '%s\n' "${pkgs[@]}" | sha256sum | cut -c1-16)"

if [[ ! -f $dir/stamp || "$(cat "$dir/stamp")" != "$want" ]]; then
  echo "gnrel firmware set-up: unpacking Debian's rustc-web 1.96, its std source and the ARM binutils into $dir" >&2
  rm -rf "$dir" .firmware/debs
  mkdir -p .firmware/debs "$dir"
  (cd .firmware/debs && apt-get download "${pkgs[@]}" >/dev/null 2>&1) || {
    apt-get update -qq && (cd .firmware/debs && apt-get download "${pkgs[@]}" >/dev/null)
  }
  for deb in .firmware/debs/*.deb; do dpkg -x "$deb" "$dir"; done
  # Only library/ of the compiler source is needed for -Zbuild-std=core.
  src="$dir/usr/src/rustc-1.96.0"
  find "$src" -mindepth 1 -maxdepth 1 ! -name library -exec rm -rf {} +
  rm -rf .firmware/debs
  echo "$want" > "$dir/stamp"
fi

if ! command -v qemu-system-arm >/dev/null 2>&1; then
  echo "gnrel firmware set-up: installing qemu-system-arm from bookworm-backports" >&2
  src=/etc/apt/sources.list.d/gnrel-bookworm-backports.sources
  if [[ ! -f $src ]]; then
    cat > "$src" <<'SRC'
# Added by gnrel's scripts/setup-firmware.sh: bookworm-backports, for qemu-system-arm at the
# version of the image's qemu-utils (installing bookworm's 7.2 would remove it).
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends -t bookworm-backports "$qemu" >/dev/null
fi
