#!/usr/bin/env bash
# Installs the build tree into a scratch prefix, then configures, builds and runs the consumer
# project against it with find_package(limoe) alone (no path into the source or build tree).
#   run_consumer.sh <build dir> <scratch dir> <consumer source dir>
set -euo pipefail
build=$1 scratch=$2 src=$3
rm -rf "$scratch/prefix" "$scratch/consumer-build"
mkdir -p "$scratch"
cmake --install "$build" --prefix "$scratch/prefix" > "$scratch/install.log"
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S "$src" -B "$scratch/consumer-build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$scratch/prefix" "${launcher[@]}" > "$scratch/configure.log" ||
  { cat "$scratch/configure.log"; exit 1; }
cmake --build "$scratch/consumer-build" > "$scratch/build.log" || { tail -40 "$scratch/build.log"; exit 1; }
# The consumer must run from the install alone: its ops library comes from the prefix.
# ldd's output is captured first: `ldd | grep -q` under pipefail fails at random, because grep
# quits at the first match and ldd then dies of SIGPIPE while still writing.
libs=$(ldd "$scratch/consumer-build/limoe_consumer")
grep -qF "$scratch/prefix/lib/liblimoe_ops.so" <<< "$libs" ||
  { echo "consumer does not load liblimoe_ops.so from the install prefix:"; echo "$libs"; exit 1; }
"$scratch/consumer-build/limoe_consumer"
