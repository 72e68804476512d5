#!/usr/bin/env bash
# The same stream on every platform (docs/reliability.md): the long streams of
# `tests/platform_stream.rs` (hashed against the record made on x86-64 Linux), as the binary
# `platform-check/` (no dependency but the runtime, so it cross-builds quickly), cross-built
# and run on aarch64 Linux under qemu-user and on x86-64 Windows (mingw-w64) under wine.
# Installs the Debian packages and rustup targets it needs when they are missing.
#
#   bash scripts/check-platforms.sh            # both
#   bash scripts/check-platforms.sh aarch64    # or: windows
set -euo pipefail
cd "$(dirname "$0")/.."
which="${1:-all}"

need=()
command -v qemu-aarch64 >/dev/null || need+=(qemu-user)
command -v aarch64-linux-gnu-gcc >/dev/null || need+=(gcc-aarch64-linux-gnu libc6-dev-arm64-cross)
command -v x86_64-w64-mingw32-gcc >/dev/null || need+=(mingw-w64)
command -v wine >/dev/null || need+=(wine64)
if [ ${#need[@]} -gt 0 ]; then
  echo "installing: ${need[*]}"
  if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
  $sudo apt-get update -q >/dev/null
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${need[@]}" >/dev/null
fi
rustup target add aarch64-unknown-linux-gnu x86_64-pc-windows-gnu >/dev/null 2>&1

if [ "$which" = all ] || [ "$which" = aarch64 ]; then
  echo "== aarch64-unknown-linux-gnu under qemu-aarch64"
  CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc \
  CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu" \
    cargo run --locked -q -p dfn-platform-check --release --target aarch64-unknown-linux-gnu
fi
if [ "$which" = all ] || [ "$which" = windows ]; then
  echo "== x86_64-pc-windows-gnu under wine"
  export WINEPREFIX="${WINEPREFIX:-$(mktemp -d)/wine}" WINEDEBUG=-all
  # Wine 8 lacks bcryptprimitives.dll, which Rust's std imports: a stand-in beside the binary.
  out=target/x86_64-pc-windows-gnu/release
  mkdir -p "$out"
  x86_64-w64-mingw32-gcc -shared -O2 -o "$out/bcryptprimitives.dll" \
    scripts/wine/bcryptprimitives.c -ladvapi32
  CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc \
  CARGO_TARGET_X86_64_PC_WINDOWS_GNU_RUNNER=wine \
    cargo run --locked -q -p dfn-platform-check --release --target x86_64-pc-windows-gnu
fi
