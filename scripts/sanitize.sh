#!/usr/bin/env bash
# Builds LiMoE-cpp with AddressSanitizer + UndefinedBehaviorSanitizer into build-asan/ and runs
# the tests with every report fatal (docs/reliability.md section 9).
#   scripts/sanitize.sh                                  the whole project, then the whole ctest suite
#   scripts/sanitize.sh --targets "ops_tests limoe_tests" [--filter CATCH_SPEC]
#                                                        only those targets; each test binary is run
#                                                        once, all its cases in one process
#   scripts/sanitize.sh --targets limoe_train --ctest '^tool\.'
#                                                        build those targets, then run the ctest tests
#                                                        matching the regex (the tool tests run the
#                                                        sanitized limoe_train of build-asan/)
#   --no-lock                                            build without the machine's build lock
#   --no-build                                           run the tests of build-asan/ as it is (while
#                                                        another sanitize.sh still builds other targets)
# Whenever ctest runs, every sanitizer report is also written to build-asan/sanitizer-reports/ and
# the run fails when one is there: a tool test that expects limoe_train to fail would otherwise
# pass on the exit status of a sanitizer abort.
# The build takes the same lock as every build on the machine (flock /tmp/limoe_build.lock) unless
# --no-lock. Either way it runs under `nice -n 19` with at most $JOBS (default 2) jobs, so it only
# takes idle CPU, and without ccache: its objects (other flags) can never be shared with the normal
# builds and would only push their objects out of the shared cache.
# LibTorch, OpenCV and OpenBLAS are not instrumented: only our code is checked, and leaks whose
# allocation stack passes through those libraries are suppressed (scripts/lsan_suppressions.txt).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${BUILD_DIR:-$ROOT/build-asan}
TARGETS="" FILTER="" CTEST_REGEX="" BUILD_STEP=1 LOCK=(flock /tmp/limoe_build.lock)
while [ $# -gt 0 ]; do
  case $1 in
    --targets) TARGETS=$2; shift 2 ;;
    --filter) FILTER=$2; shift 2 ;;
    --ctest) CTEST_REGEX=$2; shift 2 ;;
    --no-lock) LOCK=(); shift ;;
    --no-build) BUILD_STEP=0; shift ;;
    -h|--help) sed -n 2,24p "$0"; exit 0 ;;
    *) echo "sanitize.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done

# vptr is left out: it checks dynamic types against RTTI, and LibTorch's classes reach us from
# uninstrumented shared libraries. Recovery is off, so the first report ends the process.
FLAGS="-fsanitize=address,undefined -fno-sanitize=vptr -fno-sanitize-recover=all -fno-omit-frame-pointer"
export ASAN_OPTIONS="abort_on_error=1:halt_on_error=1:detect_leaks=1:detect_stack_use_after_return=0:strict_string_checks=1:check_initialization_order=1"
export LSAN_OPTIONS="suppressions=$ROOT/scripts/lsan_suppressions.txt:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:abort_on_error=1:print_stacktrace=1"
export CCACHE_DISABLE=1
JOBS=${JOBS:-2}

build_args=()
for t in $TARGETS; do build_args+=(--target "$t"); done
# Warnings are not errors here: the sanitizers change inlining, and g++ then warns about code the
# normal build compiles cleanly (the normal build keeps -Werror). The test binaries run at build time too (catch_discover_tests lists their cases), under the
# options above.
if [ "$BUILD_STEP" = 1 ]; then
  "${LOCK[@]}" nice -n 19 cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DPython3_EXECUTABLE=/usr/bin/python3 -DCMAKE_CXX_FLAGS="$FLAGS" -DLIMOE_WERROR=OFF \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
  "${LOCK[@]}" nice -n 19 cmake --build "$BUILD" -j"$JOBS" "${build_args[@]}"
fi

cd "$BUILD"
# ctest_with_reports ARGS...: ctest under nice, reports collected in $BUILD/sanitizer-reports.
ctest_with_reports() {
  local reports=$BUILD/sanitizer-reports rc n
  rm -rf "$reports" && mkdir -p "$reports"
  set +e
  ASAN_OPTIONS="$ASAN_OPTIONS:log_path=$reports/asan" UBSAN_OPTIONS="$UBSAN_OPTIONS:log_path=$reports/ubsan" \
    nice -n 19 ctest -j"$JOBS" --output-on-failure "$@" ${CTEST_ARGS:-}
  rc=$?
  set -e
  n=$(find "$reports" -type f | wc -l)
  echo "sanitize.sh: ctest $* exit $rc; sanitizer reports: $n (in $reports)"
  [ "$rc" -eq 0 ] && [ "$n" -eq 0 ]
}
if [ -z "$TARGETS" ] || [ -n "$CTEST_REGEX" ]; then
  # tests/python load liblimoe_ops into an uninstrumented Python (ASan must be the first library
  # of a process), so they are left out here; the C++ side of every op is in ops_tests.
  ctest_with_reports -E '^python' ${CTEST_REGEX:+-R "$CTEST_REGEX"}
  exit $?
fi
status=0
for t in $TARGETS; do
  bin=$(find "$BUILD" -type f -name "$t" -perm -u+x | head -1)
  case $t in *_tests) ;; *) echo "sanitize.sh: $t built (not a test binary)"; continue ;; esac
  [ -n "$bin" ] || { echo "sanitize.sh: no binary $t in $BUILD" >&2; status=1; continue; }
  echo "sanitize.sh: running $bin ${FILTER:-(all cases)}"
  set +e
  start=$SECONDS
  # CATCH_ARGS: more Catch options, e.g. "-d yes" to print each case's time as it ends.
  (cd "$BUILD" && nice -n 19 "$bin" ${FILTER:+"$FILTER"} ${CATCH_ARGS:-})
  rc=$?
  set -e
  # 77: a fixture-only binary found no fixtures (skipped).
  if [ $rc -ne 0 ] && [ $rc -ne 77 ]; then echo "sanitize.sh: $t FAILED (exit $rc)"; status=1;
  else echo "sanitize.sh: $t passed (exit $rc) in $((SECONDS - start)) s"; fi
done
exit $status
