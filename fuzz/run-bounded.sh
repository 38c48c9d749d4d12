#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, address + undefined sanitizers) in their own
# build directory and runs each for a bounded time on a copy of its seed corpus.
# Fails when any target crashes, leaks, trips a sanitizer, breaks an invariant or
# times out on one input. Prints one summary line per target.
#
#   fuzz/run-bounded.sh                  # every target, 20 s each
#   FUZZ_SECONDS=300 fuzz/run-bounded.sh galil_reply json_request
#
# Environment: FUZZ_SECONDS (per target, default 20), FUZZ_BUILD_DIR (default
# build-fuzz in the repository), FUZZ_JOBS (build jobs, default 2), CXX (default
# clang++), FUZZ_KEEP_CORPUS=1 (copy the grown corpus to $FUZZ_BUILD_DIR/corpus/<target>).
# A failing input is kept as $FUZZ_BUILD_DIR/artifacts/<target>/crash-*; replay it with
#   $FUZZ_BUILD_DIR/<target>_fuzz <that file>
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/.." && pwd)
seconds=${FUZZ_SECONDS:-20}
build=${FUZZ_BUILD_DIR:-$root/build-fuzz}
jobs=${FUZZ_JOBS:-2}
cxx=${CXX:-clang++}
all_targets=(json_request text_console galil_reply hexapod_config galil_emulator)
if [ $# -gt 0 ]; then targets=("$@"); else targets=("${all_targets[@]}"); fi

if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$here" -B "$build" -DCMAKE_CXX_COMPILER="$cxx" > "$build.configure.log" 2>&1 ||
    { cat "$build.configure.log"; echo "fuzz: configure failed" >&2; exit 1; }
  rm -f "$build.configure.log"
fi
build_targets=()
for t in "${targets[@]}"; do build_targets+=("${t}_fuzz"); done
if ! cmake --build "$build" -j "$jobs" --target "${build_targets[@]}" > "$build/build.log" 2>&1; then
  cat "$build/build.log"
  echo "fuzz: build failed" >&2
  exit 1
fi

# Leaks are findings; an undefined behaviour already aborts (-fno-sanitize-recover).
export ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"

work=$(mktemp -d "${TMPDIR:-/tmp}/hexapod-fuzz.XXXXXX")
trap 'rm -rf "$work"' EXIT
failed=0
for t in "${targets[@]}"; do
  seeds="$here/corpus/$t"
  if [ ! -d "$seeds" ]; then echo "fuzz $t: FAIL, no seed corpus $seeds"; failed=1; continue; fi
  corpus="$work/$t"
  mkdir -p "$corpus" "$build/artifacts/$t"
  cp "$seeds"/* "$corpus"/
  log="$build/artifacts/$t/last-run.log"
  # 8192 bytes: the daemon's default max_line_length, so one input can hold a longest line.
  status=0
  "$build/${t}_fuzz" "$corpus" -max_total_time="$seconds" -max_len=8192 -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$build/artifacts/$t/" > "$log" 2>&1 || status=$?
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  seeds_n=$(find "$seeds" -type f | wc -l)
  grown=$(find "$corpus" -type f | wc -l)
  if [ "$status" -eq 0 ]; then
    echo "fuzz $t: OK, ${runs:-?} inputs in ${seconds} s, corpus $seeds_n -> $grown"
  else
    failed=1
    echo "fuzz $t: FAIL (exit $status) after ${runs:-?} inputs; log $log"
    grep -E "ERROR:|invariant violated|SUMMARY:|Test unit written" "$log" | head -8 | sed 's/^/    /'
  fi
  if [ "${FUZZ_KEEP_CORPUS:-0}" = 1 ]; then
    mkdir -p "$build/corpus/$t" && cp "$corpus"/* "$build/corpus/$t"/
  fi
done
exit $failed
