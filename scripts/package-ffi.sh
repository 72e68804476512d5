#!/usr/bin/env bash
# Package the C library for shipping: dist/libdfn/{include/dfn.h, lib/libdfn.so, lib/libdfn.a}.
#
#   scripts/package-ffi.sh [OUT_DIR]     default OUT_DIR: dist/libdfn
#
# The release profile already builds libdfn.so without debug info and symbol table. Cargo's
# `strip` does not touch a static library (an archive of object files, mostly the Rust standard
# library as rustup ships it, with embedded LLVM bitcode and line tables), so the archive is
# stripped here with objcopy. The stripped archive is then checked: examples/c/stream.c links
# against it and runs. For profiling keep the unstripped build: `cargo build --profile
# profiling -p dfn-ffi` (symbols and line tables). Run by .ci/run; honours CARGO_TARGET_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-dist/libdfn}"
work=$(mktemp -d "${TMPDIR:-/tmp}/dfn-package.XXXXXX")
trap 'rm -rf "$work"' EXIT

target_dir=$(cargo metadata --format-version 1 --no-deps |
  sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')
cargo rustc -q -p dfn-ffi --lib --release --crate-type staticlib -- --print native-static-libs \
  2>"$work/rustc.log" || { cat "$work/rustc.log" >&2; exit 1; }
cargo rustc -q -p dfn-ffi --lib --release --crate-type cdylib
native=$(sed -n 's/.*native-static-libs: //p' "$work/rustc.log" | tail -1)
native="${native:--lgcc_s -lutil -lrt -lpthread -lm -ldl -lc}"

mkdir -p "$out/include" "$out/lib"
cp include/dfn.h "$out/include/"
cp "$target_dir/release/libdfn.so" "$out/lib/"
objcopy --strip-debug -R .llvmbc -R .llvmcmd "$target_dir/release/libdfn.a" "$out/lib/libdfn.a"
echo "$out/lib/libdfn.a: $(du -h "$target_dir/release/libdfn.a" | cut -f1) -> $(du -h "$out/lib/libdfn.a" | cut -f1) (stripped)"
echo "$out/lib/libdfn.so: $(du -h "$out/lib/libdfn.so" | cut -f1)"

# The stripped archive links and runs (on a fixture model).
cargo build -q --release -p dfn-cli
"$target_dir/release/dfn" fixture --out "$work/fixture.dfn" >/dev/null
# shellcheck disable=SC2086 # $native is a list of flags
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -I"$out/include" examples/c/stream.c \
  "$out/lib/libdfn.a" $native -o "$work/stream"
"$work/stream" "$work/fixture.dfn" "$work/c.bvh" >/dev/null
echo "examples/c/stream.c links against the stripped archive and runs"
