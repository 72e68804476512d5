#!/usr/bin/env bash
# Coverage-guided fuzzing of the dfn runtime (cargo-fuzz / libFuzzer; docs/fuzzing.md).
#
#   scripts/fuzz.sh <target> [seconds]   one target (default 60 s)
#   scripts/fuzz.sh all [seconds]        every target in turn, [seconds] each
#   scripts/fuzz.sh ci                   every target, a fixed number of inputs from a fixed
#                                        seed, from the committed seeds only (what CI runs:
#                                        the same inputs wherever the nightly toolchain is
#                                        the same, so a red run reproduces)
#   scripts/fuzz.sh list                 the targets
#
# Targets: model_bytes snapshot_bytes bvh_text gltf_rig ffi_calls (fuzz/fuzz_targets/).
# The working corpus is fuzz/corpus/<target>/ (git-ignored), started from the committed
# seeds in fuzz/seeds/<target>/; crashes go to fuzz/artifacts/<target>/. Prints libFuzzer's
# final numbers per target and exits non-zero when any target crashed (or failed to build).
#
# Environment: FUZZ_JOBS (libFuzzer -jobs/-workers, default 1), FUZZ_RSS_MB (default 2048),
# FUZZ_NICE (nice level of the build and the run, default 0), FUZZ_FLAGS (extra libFuzzer
# flags), CARGO_TARGET_DIR (default fuzz/target).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
FUZZ="$ROOT/fuzz"
TARGETS=(model_bytes snapshot_bytes bvh_text gltf_rig ffi_calls)
# Inputs per target in `ci` mode: about 15 s each on the CI machine.
declare -A CI_RUNS=([model_bytes]=12000 [snapshot_bytes]=30000 [bvh_text]=250000
  [gltf_rig]=30000 [ffi_calls]=4000)
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$FUZZ/target}"
NICE=(nice -n "${FUZZ_NICE:-0}")

usage() {
  sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
}

[ $# -ge 1 ] || usage
what=$1
seconds=${2:-60}
case "$seconds" in '' | *[!0-9]*) echo "seconds must be a whole number: $seconds" >&2; exit 2 ;; esac

ci=0
if [ "$what" = list ]; then
  printf '%s\n' "${TARGETS[@]}"
  exit 0
elif [ "$what" = ci ]; then
  ci=1
  seconds=120 # a guard only: the run count bounds each target
  run=("${TARGETS[@]}")
elif [ "$what" = all ]; then
  run=("${TARGETS[@]}")
else
  found=0
  for t in "${TARGETS[@]}"; do [ "$t" = "$what" ] && found=1; done
  [ $found = 1 ] || { echo "unknown target '$what' (one of: ${TARGETS[*]}, all)" >&2; exit 2; }
  run=("$what")
fi

# Tools: the nightly toolchain (cargo-fuzz needs -Z flags) and cargo-fuzz.
if ! rustup run nightly rustc --version >/dev/null 2>&1; then
  echo "== installing the nightly toolchain"
  rustup toolchain install nightly --profile minimal
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "== installing cargo-fuzz"
  "${NICE[@]}" cargo install cargo-fuzz --locked
fi

echo "== building the fuzz targets"
(cd "$FUZZ" && "${NICE[@]}" cargo +nightly fuzz build)

# Pull one libFuzzer stat (`cov: 123`) out of a line.
stat() { sed -n "s/.*[[:space:]]$1: *\([0-9][0-9]*\).*/\1/p" <<<"$2" | tail -n 1; }

summary=()
failed=0
for t in "${run[@]}"; do
  corpus="$FUZZ/corpus/$t"
  seeds="$FUZZ/seeds/$t"
  artifacts="$FUZZ/artifacts/$t"
  # `ci` starts from the seeds alone, in a fresh directory.
  [ $ci = 1 ] && corpus="$FUZZ/corpus/ci-$t" && rm -rf "$corpus"
  mkdir -p "$corpus" "$artifacts"
  # The seeds are also passed as a second (read-only) corpus dir; copying them in keeps the
  # working corpus complete on its own (for `cargo fuzz cmin` and `coverage`).
  [ -d "$seeds" ] && cp -n "$seeds"/* "$corpus"/ 2>/dev/null || true
  log="$FUZZ/artifacts/$t.log"
  flags=(-max_total_time="$seconds" -rss_limit_mb="${FUZZ_RSS_MB:-2048}" -timeout=25
    -print_final_stats=1 -artifact_prefix="$artifacts/")
  if [ $ci = 1 ]; then
    echo "== fuzzing $t: ${CI_RUNS[$t]} inputs from seed 1 (log: ${log#"$ROOT"/})"
    flags+=(-seed=1 -runs="${CI_RUNS[$t]}")
  else
    echo "== fuzzing $t for ${seconds}s (log: ${log#"$ROOT"/})"
  fi
  # -jobs sends each job's output to fuzz-<n>.log in fuzz/ (appended to the log below).
  jobs=${FUZZ_JOBS:-1}
  [ "$jobs" -gt 1 ] && flags+=(-jobs="$jobs" -workers="$jobs")
  set +e
  # shellcheck disable=SC2086 # FUZZ_FLAGS is a list of flags
  (cd "$FUZZ" && rm -f fuzz-[0-9]*.log &&
    "${NICE[@]}" cargo +nightly fuzz run "$t" "$corpus" "$seeds" -- "${flags[@]}" ${FUZZ_FLAGS:-}) >"$log" 2>&1
  rc=$?
  if [ "$jobs" -gt 1 ]; then
    cat "$FUZZ"/fuzz-[0-9]*.log >>"$log" 2>/dev/null
    rm -f "$FUZZ"/fuzz-[0-9]*.log
  fi
  set -e
  # The last status line (`#1234 DONE cov: ... ft: ... corp: 56/7Kb exec/s: ...`) and the
  # final stats (`stat::number_of_executed_units: ...`).
  last=$(grep -E '^#[0-9]+' "$log" | tail -n 1 || true)
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  eps=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
  cov=$(stat cov "$last")
  ft=$(stat ft "$last")
  corp=$(sed -n 's/.*corp: *\([0-9]*\/[0-9]*[kKMG]*b*\).*/\1/p' <<<"$last" | tail -n 1)
  files=$(find "$corpus" -type f | wc -l)
  line="$t: execs=${execs:-?} exec/s=${eps:-?} cov=${cov:-?} ft=${ft:-?} corp=${corp:-?} corpus_files=$files"
  if [ $rc -ne 0 ]; then
    failed=1
    crash=$(grep -Eo '(crash|leak|timeout|oom|slow-unit)-[0-9a-f]+' "$log" | tail -n 1 || true)
    line="$line  FAILED (exit $rc${crash:+, artifact fuzz/artifacts/$t/$crash})"
    echo "---- $t failed; the end of its log:"
    grep -E 'panicked at|ERROR: libFuzzer|SUMMARY|Test unit written|^thread' "$log" | head -n 20 || true
    tail -n 25 "$log"
  fi
  echo "$line"
  summary+=("$line")
done

echo "== summary"
printf '%s\n' "${summary[@]}"
exit $failed
