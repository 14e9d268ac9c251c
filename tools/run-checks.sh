#!/bin/sh
# make check, stage by stage (README.md, "Build and test", says which tests each one runs):
#   release  BUILD       every suite
#   asan     ASAN_BUILD  gcc, ASan + UBSan, OpenMP and Fortran: every suite but install,
#                        harness, scene-threads, mpi and python; then python with libasan preloaded
#   tsan     TSAN_BUILD  clang, TSan, LLVM's libomp with Archer: suite 'threads'
#   fuzz     FUZZ_BUILD  clang, libFuzzer: fuzz_api and fuzz_scene for FUZZ_SECONDS in all
# then one closing line "N passed, N failed" (tools/test_summary.py) over every test case.
# A stage that does not build, or cannot run, counts as a failure; no stage's old log is read.
#
#   run-checks.sh BUILD ASAN_BUILD TSAN_BUILD FUZZ_BUILD FUZZ_SECONDS PYTHON
# CLANG and CLANGXX (default clang, clang++) name the compilers of the TSan and fuzz stages.
set -u
build=$1 asan_build=$2 tsan_build=$3 fuzz_build=$4 fuzz_seconds=$5 python=$6
clang=${CLANG:-clang}
here=$(cd "$(dirname "$0")" && pwd)

# Each fuzz harness gets at least 1 s: libFuzzer reads -max_total_time=0 as "no limit".
case "$fuzz_seconds" in
  '' | *[!0-9]*) fuzz_seconds_ok=no ;;
  *) [ "$fuzz_seconds" -ge 2 ] && fuzz_seconds_ok=yes || fuzz_seconds_ok=no ;;
esac
if [ "$fuzz_seconds_ok" = no ]; then
  echo "run-checks: FUZZ_SECONDS=$fuzz_seconds: must be a whole number of seconds, at least 2 (1 s per harness)" >&2
  exit 2
fi

status=0
logs=""     # STAGE=testlog.json for tools/test_summary.py
results=""  # --result NAME=STATUS for what meson does not log
timings=""

fail_stage() {  # NAME STATUS: a stage that did not build or run, counted as one failure
  results="$results --result $1=$2"
  status=1
}

# build_dir DIR [TARGET...]: configures DIR by the Makefile's rule when it has no build.ninja,
# then compiles it (only the TARGETs, if given).
build_dir() {
  dir=$1
  shift
  { [ -f "$dir/build.ninja" ] || make --no-print-directory "$dir/build.ninja"; } && meson compile -C "$dir" "$@"
}

# run_tests STAGE DIR LOGBASE [meson test arguments]: runs tests of the built DIR into a fresh
# log (deleted first, so that a run that writes none is not read stale): DIR/meson-logs/
# LOGBASE.json, or LOGBASE-PROGRAM.json with --wrapper "PROGRAM ...", as meson names it then.
run_tests() {
  stage=$1 dir=$2 logbase=$3 log=$3
  shift 3
  previous=""
  for argument in "$@"; do
    [ "$previous" = --wrapper ] && log="$log-$(basename "${argument%% *}")"
    previous=$argument
  done
  rm -f "$dir/meson-logs/$log.json"
  meson test -C "$dir" --no-rebuild --logbase "$logbase" --print-errorlogs --num-processes 2 "$@" || status=1
  logs="$logs $stage=$dir/meson-logs/$log.json"
}

stage_began=0
begin_stage() {  # NAME DESCRIPTION
  echo "== $2"
  stage_name=$1
  stage_began=$(date +%s)
}
end_stage() {
  timings="$timings $stage_name $(($(date +%s) - stage_began))s"
}

begin_stage release "tests (release build: $build)"
if build_dir "$build"; then
  run_tests release "$build" testlog
else
  fail_stage release-build failed
fi
end_stage

begin_stage asan "tests under AddressSanitizer + UndefinedBehaviorSanitizer ($asan_build)"
if build_dir "$asan_build"; then
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
  # Not install: test_install links an uninstrumented program against the instrumented library
  # (check_symbols is the release build's). Not harness: it tests tools/ in Python, no C. Not
  # scene-threads: laplacian_orders again, on two threads for TSan; suite scene runs it here.
  # Not python: below, with the runtime preloaded. Not mpi: mpirun and OpenMPI's runtime are
  # not instrumented, and OpenMPI keeps memory to its exit that LeakSanitizer reports.
  run_tests asan "$asan_build" testlog --timeout-multiplier 4 \
    --no-suite install --no-suite harness --no-suite scene-threads --no-suite mpi --no-suite python
  # The Python interpreter is not instrumented, so ASan's runtime must come first: preloaded,
  # with libstdc++ (the interpreter does not link it; loaded later, ASan would not intercept
  # its __cxa_throw and would abort at the library's first exception). Leak checking is off:
  # the interpreter keeps memory to its exit by design.
  preload="$(cc -print-file-name=libasan.so):$(c++ -print-file-name=libstdc++.so)"
  run_tests asan-python "$asan_build" testlog-python --timeout-multiplier 4 --suite python \
    --wrapper "env LD_PRELOAD=$preload ASAN_OPTIONS=detect_leaks=0:abort_on_error=1"
  unset ASAN_OPTIONS UBSAN_OPTIONS
else
  fail_stage asan-build failed
fi
end_stage

begin_stage tsan "threaded tests under ThreadSanitizer with LLVM's OpenMP and Archer ($tsan_build)"
# Archer (LLVM's OpenMP tool for TSan, in Debian's libomp-N-dev beside libomp.so) tells TSan
# about libomp's own synchronisation (barriers, the end of a parallel loop), which libomp is
# not instrumented for: without it, TSan reports races between iterations that a barrier orders.
archer="$(dirname "$(readlink -f "$(command -v "$clang" || echo /nonexistent/clang)")")/../lib/libarcher.so"
if ! command -v "$clang" >/dev/null 2>&1; then
  echo "run-checks: $clang not found: the ThreadSanitizer stage did not run" >&2
  fail_stage tsan not-run
elif [ ! -f "$archer" ]; then
  echo "run-checks: no $archer (libomp-dev): the ThreadSanitizer stage did not run" >&2
  fail_stage tsan not-run
elif build_dir "$tsan_build" test_threads test_apply_many test_laplacian test_scene; then
  # ignore_noninstrumented_modules: accesses inside uninstrumented libraries (libomp, GSL,
  # libstdc++) are not reported; Archer supplies libomp's ordering instead.
  export OMP_TOOL_LIBRARIES="$archer"
  export TSAN_OPTIONS="ignore_noninstrumented_modules=1:second_deadlock_stack=1:suppressions=$here/tsan.supp"
  run_tests tsan "$tsan_build" testlog --timeout-multiplier 4 --suite threads
  unset OMP_TOOL_LIBRARIES TSAN_OPTIONS
else
  fail_stage tsan-build failed
fi
end_stage

begin_stage fuzz "fuzzing for ${fuzz_seconds}s ($fuzz_build)"
if ! command -v "$clang" >/dev/null 2>&1; then
  echo "run-checks: $clang not found: fuzzing did not run" >&2
  fail_stage fuzz not-run
elif build_dir "$fuzz_build" fuzz_api fuzz_scene; then
  # Two thirds of the time for the approximation API, one third for scenes (each >= 1 s).
  api_seconds=$((fuzz_seconds * 2 / 3))
  for harness in "fuzz_api tests/fuzz/corpus $api_seconds" \
                 "fuzz_scene tests/fuzz/scene_corpus $((fuzz_seconds - api_seconds))"; do
    set -- $harness
    corpus="$fuzz_build/corpus_$1"
    mkdir -p "$corpus"
    cp "$2"/* "$corpus"/ 2>/dev/null || true
    rm -f "$fuzz_build/$1.log"
    if ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1 \
       "$fuzz_build/tests/fuzz/$1" -max_total_time="$3" -timeout=10 -rss_limit_mb=4096 \
       -print_final_stats=1 -artifact_prefix="$fuzz_build/$1-" "$corpus" > "$fuzz_build/$1.log" 2>&1; then
      echo "$1 (${3}s): $(grep -E "stat::number_of_executed_units" "$fuzz_build/$1.log" | tail -1)"
      results="$results --result $1=passed"
    else
      tail -40 "$fuzz_build/$1.log"
      fail_stage "$1" failed
    fi
  done
else
  fail_stage fuzz-build failed
fi
end_stage

echo "== wall time per stage:$timings"
"$python" "$here/test_summary.py" $results $logs || status=1
exit $status
