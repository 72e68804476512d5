#!/usr/bin/env bash
# The Rust side under sanitizers (docs/reliability.md, "Threads"): the runtime's and the C ABI's
# own code, std included, instrumented by rustc's AddressSanitizer and ThreadSanitizer.
#
#   scripts/sanitize.sh [address|thread|all]   (default all)
#
# - address: `dfn`'s unit tests (every kernel of `nn::isa` against the reference, on this
#   CPU's instruction sets), the thread and crowd tests, and every test of `dfn-ffi` (the C ABI
#   with NULL, misaligned and short buffers).
# - thread: the tests that share a model between threads and move characters and crowd chunks
#   between them (`dfn`: threads, crowd; `dfn-ffi`: api, crowd).
#
# Sanitizers need a nightly rustc and std rebuilt with them (`-Zbuild-std`, the `rust-src`
# component; both installed when missing). The project itself builds on stable; this script
# only checks it. Builds go to target/sanitize-<kind>/ (a few minutes each from cold).
set -euo pipefail
cd "$(dirname "$0")/.."
what=${1:-all}
case "$what" in address | thread) kinds=("$what") ;; all) kinds=(address thread) ;;
  *) echo "usage: $0 [address|thread|all]" >&2; exit 2 ;;
esac

if ! rustup run nightly rustc --version >/dev/null 2>&1; then
  rustup toolchain install nightly --profile minimal
fi
if ! rustup component list --toolchain nightly --installed | grep -q '^rust-src'; then
  rustup component add rust-src --toolchain nightly
fi
host=$(rustup run nightly rustc -vV | sed -n 's/^host: //p')

for kind in "${kinds[@]}"; do
  echo "== ${kind} sanitizer ($host)"
  export CARGO_TARGET_DIR="$PWD/target/sanitize-$kind"
  export RUSTFLAGS="-Zsanitizer=$kind"
  export RUSTDOCFLAGS="-Zsanitizer=$kind"
  # Every report fails the run; ASan's leak check too.
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1"
  export TSAN_OPTIONS="halt_on_error=1:abort_on_error=1"
  common=(+nightly test -Zbuild-std --target "$host" --release)
  if [ "$kind" = address ]; then
    cargo "${common[@]}" -p dfn --lib --test threads --test crowd
    cargo "${common[@]}" -p dfn-ffi --tests
  else
    cargo "${common[@]}" -p dfn --test threads --test crowd
    cargo "${common[@]}" -p dfn-ffi --test api --test crowd
  fi
done
echo "== sanitizers: no report"
