#!/bin/sh
# make check: the release build's tests, the same tests under ASan + UBSan, and a bounded fuzz
# run; then one closing line "N passed, N failed" counted over every test case.
set -u
build=$1 asan_build=$2 fuzz_build=$3 fuzz_seconds=$4 python=$5
status=0
logs=""
failed_stages=""

echo "== tests (release build: $build)"
meson test -C "$build" --print-errorlogs --num-processes 2 || status=1
logs="$logs $build/meson-logs/testlog.json"

echo "== tests under AddressSanitizer + UndefinedBehaviorSanitizer ($asan_build)"
[ -f "$asan_build/build.ninja" ] || make --no-print-directory "$asan_build/build.ninja" || status=1
if meson compile -C "$asan_build"; then
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    meson test -C "$asan_build" --print-errorlogs --num-processes 2 --no-suite slow --timeout-multiplier 4 || status=1
  logs="$logs $asan_build/meson-logs/testlog.json"
else
  status=1
  failed_stages="$failed_stages --failed-stage sanitizer-build"
fi

fuzz_result=skipped
if command -v clang >/dev/null 2>&1; then
  echo "== fuzzing for ${fuzz_seconds}s ($fuzz_build)"
  [ -f "$fuzz_build/build.ninja" ] || make --no-print-directory "$fuzz_build/build.ninja" || status=1
  if meson compile -C "$fuzz_build" fuzz_api fuzz_scene; then
    fuzz_result=passed
    # Two thirds of the time for the approximation API, one third for scenes.
    api_seconds=$((fuzz_seconds * 2 / 3))
    for harness in "fuzz_api tests/fuzz/corpus $api_seconds" \
                   "fuzz_scene tests/fuzz/scene_corpus $((fuzz_seconds - api_seconds))"; do
      set -- $harness
      corpus="$fuzz_build/corpus_$1"
      mkdir -p "$corpus"
      cp "$2"/* "$corpus"/ 2>/dev/null || true
      if ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1 \
         "$fuzz_build/tests/fuzz/$1" -max_total_time="$3" -timeout=10 -rss_limit_mb=4096 \
         -print_final_stats=1 -artifact_prefix="$fuzz_build/$1-" "$corpus" > "$fuzz_build/$1.log" 2>&1; then
        echo "$1: $(grep -E "stat::number_of_executed_units" "$fuzz_build/$1.log" | tail -1)"
      else
        fuzz_result=failed
        status=1
        tail -40 "$fuzz_build/$1.log"
      fi
    done
  else
    fuzz_result=failed
    status=1
  fi
fi

"$python" tools/test_summary.py --fuzz "$fuzz_result" $failed_stages $logs || status=1
exit $status
