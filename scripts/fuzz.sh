#!/usr/bin/env bash
# Runs one libFuzzer target of fuzz/ (docs/reliability.md section 8):
#   scripts/fuzz.sh [--no-lock] TARGET SECONDS [RUNS]   e.g. scripts/fuzz.sh fuzz_kitti_bin 600 1000000
# Builds fuzz/ with clang++ into build-fuzz/ (under the same build lock as every other build unless
# --no-lock; always `nice -n 19`, at most 2 jobs), writes seeds from the fixtures into
# build-fuzz/work/TARGET/seeds, then fuzzes under `nice -n 19` until SECONDS have passed or RUNS
# inputs ran (0 = no limit). Findings (crash-*, leak-*, timeout-*) land in
# build-fuzz/work/TARGET/findings; the grown corpus is kept there for the next run
# ($LIMOE_FUZZ_WORK replaces build-fuzz/work).
# Needs clang and libclang-rt-14-dev (scripts/install_deps.sh --fuzz).
set -euo pipefail
LOCK=(flock /tmp/limoe_build.lock)
if [ "${1:-}" = "--no-lock" ]; then LOCK=(); shift; fi
[ $# -ge 2 ] || { sed -n 2,10p "$0"; exit 2; }
TARGET=$1 SECONDS_LIMIT=$2 RUNS=${3:-0}
[ "$RUNS" != 0 ] || RUNS=-1  # libFuzzer: -runs=0 would only replay the corpus, -1 is no limit
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${LIMOE_FUZZ_BUILD:-$ROOT/build-fuzz}
WORK=${LIMOE_FUZZ_WORK:-$BUILD/work}/$TARGET
PY=/usr/bin/python3

# No ccache: these objects (clang, fuzzer flags) are never shared with the normal builds.
"${LOCK[@]}" nice -n 19 bash -c "
  cmake -S '$ROOT/fuzz' -B '$BUILD' -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DCMAKE_CXX_COMPILER=clang++ >/dev/null &&
  cmake --build '$BUILD' -j2 --target '$TARGET'"

mkdir -p "$WORK/corpus" "$WORK/findings"
rm -rf "$WORK/seeds"
"$PY" "$ROOT/scripts/fuzz_seeds.py" "$TARGET" "$WORK/seeds"

# The readers are not bounded by the input size libFuzzer picks; 1 MiB covers every seed prefix.
# Leaks are reported, except those whose allocation stack passes through LibTorch and the other
# uninstrumented libraries (scripts/lsan_suppressions.txt says which and why: LibTorch's zip
# reader leaks its state when it refuses an archive).
# One thread: the readers are serial, and ATen's OpenMP pool only spins against the other jobs.
export OMP_NUM_THREADS=1
export ASAN_OPTIONS=${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$ROOT/scripts/lsan_suppressions.txt:print_suppressions=0}
cd "$WORK/findings"
set +e
nice -n 19 "$BUILD/$TARGET" -max_total_time="$SECONDS_LIMIT" -runs="$RUNS" -max_len=1048576 \
  -rss_limit_mb=4096 -timeout=20 -print_final_stats=1 -artifact_prefix="$WORK/findings/" \
  "$WORK/corpus" "$WORK/seeds" 2>&1 | tee "$WORK/last_run.log" | grep -E "^#|Done|ERROR|SUMMARY|stat::|fuzz:" | tail -40
rc=${PIPESTATUS[0]}
set -e
runs=$(grep -oE "^Done [0-9]+ runs in [0-9]+ second" "$WORK/last_run.log" | tail -1)
echo "fuzz.sh: $TARGET: exit $rc; ${runs:-no 'Done' line (a finding stopped it)}; findings: $(ls "$WORK/findings" | wc -l) in $WORK/findings"
exit "$rc"
