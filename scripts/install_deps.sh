#!/usr/bin/env bash
# Installs every Debian package LiMoE-cpp needs to build, test and run (safe to run twice).
# Not for: building the project (see scripts/build.sh).
#   scripts/install_deps.sh            what the build, the tests and CI need
#   scripts/install_deps.sh --fuzz     also clang and libFuzzer's runtime, for fuzz/ (scripts/fuzz.sh);
#                                      CI does not install them
set -euo pipefail

PKGS=(
  cmake g++ ninja-build ccache git
  libtorch-dev python3-torch python3-numpy
  libopenblas0-pthread            # fast BLAS behind libblas.so.3 (reference BLAS is ~35x slower)
  libgloo-dev                     # headers ProcessGroupGloo.hpp needs (c10d distributed)
  libeigen3-dev libopencv-dev libopencv-contrib-dev
  nlohmann-json3-dev catch2 libcli11-dev
  libtcmalloc-minimal4
)

# Fuzz-only: clang 14 and its compiler-rt (libFuzzer, -fsanitize=fuzzer). Not in the default set.
FUZZ_PKGS=(clang libclang-rt-14-dev)
if [ "${1:-}" = "--fuzz" ]; then PKGS+=("${FUZZ_PKGS[@]}"); fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "[install_deps] installing: ${missing[*]}"
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "[install_deps] all ${#PKGS[@]} packages already installed"
fi

# libtorch links the generic libblas.so.3: make sure it resolves to OpenBLAS, not netlib.
arch_dir=/usr/lib/x86_64-linux-gnu
if [ -d "$arch_dir/openblas-pthread" ]; then
  $SUDO update-alternatives --set "libblas.so.3-x86_64-linux-gnu" "$arch_dir/openblas-pthread/libblas.so.3" >/dev/null 2>&1 || true
  $SUDO update-alternatives --set "liblapack.so.3-x86_64-linux-gnu" "$arch_dir/openblas-pthread/liblapack.so.3" >/dev/null 2>&1 || true
fi
blas=$(readlink -f "$arch_dir/libblas.so.3" || true)
echo "[install_deps] libblas.so.3 -> $blas"
case "$blas" in
  *openblas*) ;;
  *) echo "[install_deps] WARNING: libblas.so.3 is not OpenBLAS; torch::mm will be ~35x slower" >&2 ;;
esac
