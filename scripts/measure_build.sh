#!/usr/bin/env bash
# Measures the cold build as a newcomer meets it (docs/benchmarks.md, "Build time"): a fresh build
# folder, ccache off, packages already installed. Prints the wall time of the demo's build (what
# `bash scripts/demo.sh` compiles: limoe_train alone), then of the rest of the tree (tests,
# benches), and the number of compiler runs of each.
#   scripts/measure_build.sh [BUILD_DIR]      (default: a temporary folder, removed at the end)
# Extra CMake arguments come from $CMAKE_ARGS (e.g. CMAKE_ARGS=-DLIMOE_UNITY_BUILD=OFF).
# It takes the whole machine for 15-50 minutes: run it alone (it waits for the build lock
# /tmp/limoe_build.lock that the development scripts share, if present).
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-$(mktemp -d /tmp/limoe-cold-build.XXXXXX)}
keep=${1:+yes}
export CCACHE_DISABLE=1
jobs=${JOBS:-$(nproc)}

step() {  # step NAME TARGET...: build the targets, print seconds and compiler runs
  local name=$1; shift
  local before after start end
  before=$(grep -vc '^#' "$dir/.ninja_log" 2>/dev/null || echo 0)
  start=$(date +%s.%N)
  cmake --build "$dir" -j "$jobs" "$@" > "$dir/$name.log"
  end=$(date +%s.%N)
  after=$(grep -vc '^#' "$dir/.ninja_log")
  printf '%-28s %7.1f s  %4d build steps\n' "$name" "$(echo "$end - $start" | bc)" "$((after - before))"
}

run() {
  echo "cold build of $(git rev-parse --short HEAD) in $dir, $jobs jobs, $(nproc) cores, ccache off"
  local start end
  start=$(date +%s.%N)
  # shellcheck disable=SC2086
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DPython3_EXECUTABLE=/usr/bin/python3 \
    ${CMAKE_ARGS:-} > "$dir/configure.log"
  end=$(date +%s.%N)
  printf '%-28s %7.1f s\n' "configure" "$(echo "$end - $start" | bc)"
  step "demo build (limoe_train)" --target limoe_train
  step "rest (tests, benches)"
  echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
}

if [ -e /tmp/limoe_build.lock ] && command -v flock > /dev/null; then
  exec 9> /tmp/limoe_build.lock
  flock 9
fi
run
[ -n "$keep" ] || rm -rf "$dir"
