#!/usr/bin/env bash
# Checks of the C ABI (docs/c-api.md), run by .ci/run; safe to run again and again from any clone.
#
#   scripts/check-ffi.sh           check everything, exit non-zero on the first failure
#   scripts/check-ffi.sh --bless   regenerate include/dfn.h instead of verifying it (then runs
#                                  the other checks)
#
# 1. cbindgen 0.29.4 (pinned; installed with `cargo install --locked` when missing or another
#    version) regenerates the header from ffi/ and it must equal the checked-in include/dfn.h.
# 2. Every function the header declares is defined by libdfn.a.
# 3. libdfn.a is built in release mode; its native link flags come from rustc.
# 4. examples/c/stream.c builds with cc -std=c99 -Wall -Wextra -Werror -pedantic against it and
#    runs on a fixture model written by `dfn fixture` (a known model at the real sizes; the
#    bundled trained model is exercised by the Rust tests).
# 5. Its BVH matches the BVH that `dfn generate` writes for the same seed (same stream through
#    the C ABI and the Rust API; checks the example's own BVH/Euler code).
# 6. examples/c/rig.c builds the same way and drives the project's assets/mannequin.glb: binds
#    it, streams 5 s, retargets every frame; the same skeleton described from arrays
#    (dfn_rig_new) gives the same local transforms.
# 7. examples/c/steer.c builds the same way and steers a character of the bundled controllable
#    model (assets/models/dfn-control.dfn) around a square of waypoints, printing the root
#    positions it reaches: every corner must be reached (within 0.5 m, in at most 8 s each).
# 8. All three examples run again under valgrind: 0 errors, 0 bytes definitely/indirectly/
#    possibly lost, and the same output.
# 9. examples/c/threads.c shares one model between 4 pthreads and moves 8 characters between
#    them: the same streams as on one thread; again under ASan + UBSan and under helgrind.
# 10. The header compiles as C++17 (examples/c/header_check.cpp) and as C99/C11/C17.
#
# Honours CARGO_TARGET_DIR. Needs cargo, cc, c++, valgrind (installed with apt-get if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=never

CBINDGEN_VERSION=0.29.4
BLESS=0
case "${1:-}" in
  --bless) BLESS=1 ;;
  "") ;;
  *) echo "usage: $0 [--bless]" >&2; exit 2 ;;
esac

start=$(date +%s)
step_start=$start
step() {
  local t
  t=$(date +%s)
  if [ -n "${step_name:-}" ]; then echo "   ($((t - step_start)) s)"; fi
  step_name=$1
  step_start=$t
  echo "-- ffi: $1"
}

work=$(mktemp -d "${TMPDIR:-/tmp}/dfn-check-ffi.XXXXXX")
trap 'rm -rf "$work"' EXIT

# ---------------------------------------------------------------------------------------------
step "cbindgen $CBINDGEN_VERSION"
cargo_bin="${CARGO_HOME:-$HOME/.cargo}/bin"
export PATH="$cargo_bin:$PATH"
if [ "$(cbindgen --version 2>/dev/null || true)" != "cbindgen $CBINDGEN_VERSION" ]; then
  echo "installing cbindgen $CBINDGEN_VERSION (found: $(cbindgen --version 2>/dev/null || echo none))"
  # Its own target dir, so the workspace's CARGO_TARGET_DIR is not filled with cbindgen's build.
  CARGO_TARGET_DIR="$work/cbindgen-build" \
    cargo install cbindgen --version "$CBINDGEN_VERSION" --locked --quiet --force
fi
cbindgen --version

# Generated into a scratch file (cbindgen's --verify rewrites the file it checks), then compared.
cbindgen --quiet --config ffi/cbindgen.toml --output "$work/dfn.h" ffi
if [ "$BLESS" = 1 ]; then
  cp "$work/dfn.h" include/dfn.h
  echo "regenerated include/dfn.h"
elif ! diff -u include/dfn.h "$work/dfn.h" >"$work/header.diff"; then
  head -60 "$work/header.diff"
  echo "include/dfn.h is out of date: run scripts/check-ffi.sh --bless and commit it" >&2
  exit 1
else
  echo "include/dfn.h matches a fresh generation"
fi

# ---------------------------------------------------------------------------------------------
step "build libdfn.a (release)"
target_dir=$(cargo metadata --format-version 1 --no-deps |
  sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')
lib="$target_dir/release/libdfn.a"
cargo rustc -p dfn-ffi --lib --release --crate-type staticlib -- --print native-static-libs \
  2>"$work/rustc.log" || { cat "$work/rustc.log" >&2; exit 1; }
native=$(sed -n 's/.*native-static-libs: //p' "$work/rustc.log" | tail -1)
if [ -z "$native" ]; then
  native="-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc"
  echo "rustc printed no native-static-libs; using the Linux default"
fi
echo "$lib ($(du -h "$lib" | cut -f1)); link with: $native"

declared=$(grep -o '\bdfn_[a-z0-9_]*(' include/dfn.h | tr -d '(' | sort -u)
defined=$(nm -g --defined-only "$lib" 2>/dev/null | awk '$2 == "T" { print $3 }' | grep '^dfn_' | sort -u)
missing=$(comm -23 <(echo "$declared") <(echo "$defined"))
if [ -n "$missing" ]; then
  echo "declared in include/dfn.h but not defined by libdfn.a: $missing" >&2
  exit 1
fi
echo "all $(echo "$declared" | wc -l) functions of the header are in the library"

# ---------------------------------------------------------------------------------------------
step "fixture model"
# The CLI alone: it builds without the trainer (burn), so this is cheap also after
# `cargo test --workspace --release` (only dfn-train and dfn-cli are rebuilt without burn).
cargo build -q --release -p dfn-cli
dfn_cli="$target_dir/release/dfn"
"$dfn_cli" fixture --out "$work/fixture.dfn"

# ---------------------------------------------------------------------------------------------
step "build and run examples/c/stream.c"
# shellcheck disable=SC2086 # $native is a list of flags
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -Iinclude examples/c/stream.c "$lib" $native \
  -o "$work/stream"
"$work/stream" "$work/fixture.dfn" "$work/c.bvh" | tee "$work/stream.out"

# ---------------------------------------------------------------------------------------------
step "build and run examples/c/rig.c on assets/mannequin.glb"
# shellcheck disable=SC2086 # $native is a list of flags
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -Iinclude examples/c/rig.c "$lib" $native \
  -o "$work/rig"
"$work/rig" "$work/fixture.dfn" assets/mannequin.glb | tee "$work/rig.out"
grep -q '^current tick: hips translation' "$work/rig.out" ||
  { echo "the rig example did not finish" >&2; exit 1; }
grep -q '^array rig (dfn_rig_new): local transforms equal' "$work/rig.out" ||
  { echo "the array rig of the rig example differs from the glTF rig" >&2; exit 1; }

# ---------------------------------------------------------------------------------------------
step "build and run examples/c/steer.c on the bundled controllable model"
# shellcheck disable=SC2086 # $native is a list of flags
cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -Iinclude examples/c/steer.c "$lib" $native \
  -o "$work/steer"
"$work/steer" assets/models/dfn-control.dfn | tee "$work/steer.out"
[ "$(grep -c '^corner [0-3] .*: reached after' "$work/steer.out")" = 4 ] ||
  { echo "the steer example did not reach every corner" >&2; exit 1; }
grep -q '^snapshot with steering: .*: yes$' "$work/steer.out" ||
  { echo "the steer example's snapshot did not reproduce the stream" >&2; exit 1; }
grep -q '^steer: done' "$work/steer.out" ||
  { echo "the steer example did not finish" >&2; exit 1; }

# ---------------------------------------------------------------------------------------------
step "cross-check the C example's BVH with dfn generate"
# Character A starts from seed state 0 with RNG seed 1 and the C example records every tick,
# so its frames are the ones `dfn generate` writes for that seed state and seed.
seed0=$(sed -n 's/^A: seed state \([^,]*\), RNG seed 1;.*/\1/p' "$work/stream.out")
[ -n "$seed0" ] || { echo "the C example did not print A's seed state" >&2; exit 1; }
"$dfn_cli" generate --model "$work/fixture.dfn" \
  --seed-state "$seed0" --seed 1 --seconds 10 --out "$work/rust.bvh"
tokens() { grep -v '^Frames:' "$1" | tr -s ' \t\r' '\n\n\n' | sed '/^$/d'; }
tokens "$work/c.bvh" >"$work/c.tok"
tokens "$work/rust.bvh" >"$work/rust.tok"
n=$(wc -l <"$work/rust.tok")
[ "$(wc -l <"$work/c.tok")" -ge "$n" ] || { echo "the C BVH is shorter than dfn generate's" >&2; exit 1; }
head -n "$n" "$work/c.tok" | paste -d' ' - "$work/rust.tok" | awk -v tol=0.01 '
  function abs(x) { return x < 0 ? -x : x }
  {
    num = "^[-+]?[0-9]*[.]?[0-9]+([eE][-+]?[0-9]+)?$"
    if ($1 ~ num && $2 ~ num) {
      d = abs($1 - $2); if (d > 180) d = abs(360 - d)   # angles: -180 and 180 are equal
      if (d > max) max = d
      if (d > tol && bad++ < 5) print "token " NR ": " $1 " vs " $2
    } else if ($1 != $2 && bad++ < 5) print "token " NR ": " $1 " vs " $2
  }
  END {
    printf "C BVH vs dfn generate: %d tokens, max difference %g, %d mismatches\n", NR, max, bad
    exit bad > 0
  }'

# ---------------------------------------------------------------------------------------------
step "valgrind"
if ! command -v valgrind >/dev/null; then
  (apt-get update -qq && apt-get install -y -qq valgrind) >/dev/null
fi
valgrind --leak-check=full --show-leak-kinds=definite,indirect,possible \
  --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=1 \
  "$work/stream" "$work/fixture.dfn" "$work/valgrind.bvh" >"$work/valgrind.out" 2>"$work/valgrind.log" ||
  { cat "$work/valgrind.log" >&2; echo "valgrind found errors or leaks" >&2; exit 1; }
grep -E "ERROR SUMMARY|definitely lost|indirectly lost|possibly lost|in use at exit" "$work/valgrind.log" |
  sed 's/^==[0-9]*== */valgrind: /'
cmp -s "$work/c.bvh" "$work/valgrind.bvh" || { echo "the BVH differs under valgrind" >&2; exit 1; }
valgrind --leak-check=full --show-leak-kinds=definite,indirect,possible \
  --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=1 \
  "$work/rig" "$work/fixture.dfn" assets/mannequin.glb >"$work/valgrind-rig.out" \
  2>"$work/valgrind-rig.log" ||
  { cat "$work/valgrind-rig.log" >&2; echo "valgrind found errors or leaks in rig.c" >&2; exit 1; }
grep -E "ERROR SUMMARY|definitely lost|indirectly lost|possibly lost|in use at exit" \
  "$work/valgrind-rig.log" | sed 's/^==[0-9]*== */valgrind (rig): /'
cmp -s "$work/rig.out" "$work/valgrind-rig.out" ||
  { echo "the rig example's output differs under valgrind" >&2; exit 1; }
valgrind --leak-check=full --show-leak-kinds=definite,indirect,possible \
  --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=1 \
  "$work/steer" assets/models/dfn-control.dfn >"$work/valgrind-steer.out" 2>"$work/valgrind-steer.log" ||
  { cat "$work/valgrind-steer.log" >&2; echo "valgrind found errors or leaks in steer.c" >&2; exit 1; }
grep -E "ERROR SUMMARY|definitely lost|indirectly lost|possibly lost|in use at exit" \
  "$work/valgrind-steer.log" | sed 's/^==[0-9]*== */valgrind (steer): /'
cmp -s "$work/steer.out" "$work/valgrind-steer.out" ||
  { echo "the steer example's output differs under valgrind" >&2; exit 1; }

# ---------------------------------------------------------------------------------------------
step "examples/c/threads.c: one model, characters moved between 4 pthreads"
# shellcheck disable=SC2086 # $native is a list of flags
cc -std=c99 -Wall -Wextra -Werror -pedantic -pthread -O2 -Iinclude examples/c/threads.c "$lib" \
  $native -o "$work/threads"
"$work/threads" assets/models/dfn-control.dfn | tail -n 1
# The same under AddressSanitizer + UndefinedBehaviorSanitizer (the C side is instrumented,
# the Rust library is not: its calls are checked at the boundary), and under helgrind (the
# whole process, the library included: no data race), on fewer ticks.
# shellcheck disable=SC2086
cc -std=c99 -Wall -Wextra -Werror -pthread -O1 -g -fsanitize=address,undefined \
  -fno-omit-frame-pointer -Iinclude examples/c/threads.c "$lib" $native -o "$work/threads-asan"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  "$work/threads-asan" assets/models/dfn-control.dfn | tail -n 1 | sed 's/^/asan+ubsan: /'
valgrind --tool=helgrind --error-exitcode=3 "$work/threads" assets/models/dfn-control.dfn 100 \
  >"$work/helgrind.out" 2>"$work/helgrind.log" ||
  { cat "$work/helgrind.log" >&2; echo "helgrind found errors in threads.c" >&2; exit 1; }
grep -q '^threads: same streams$' "$work/helgrind.out" ||
  { echo "the threads example's streams differ under helgrind" >&2; exit 1; }
grep -E "ERROR SUMMARY" "$work/helgrind.log" | sed 's/^==[0-9]*== */helgrind: /'

# ---------------------------------------------------------------------------------------------
step "header as C++17, C99, C11, C17"
c++ -std=c++17 -Wall -Wextra -Werror -pedantic -Iinclude -fsyntax-only examples/c/header_check.cpp
for std in c99 c11 c17; do
  printf '#include "dfn.h"\nint main(void) { return dfn_abi_version() != DFN_ABI_VERSION; }\n' |
    cc -std=$std -Wall -Wextra -Werror -pedantic -Wstrict-prototypes -Iinclude -x c -fsyntax-only -
done
echo "ok"


t=$(date +%s)
echo "   ($((t - step_start)) s)"
echo "-- ffi: all checks passed in $((t - start)) s"
