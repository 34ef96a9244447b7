// Thread setup and BLAS detection through the dynamic loader (dladdr on sgemm_).
#include "limoe/io/runtime.h"

#include <ATen/Parallel.h>
#include <ATen/ATen.h>
#include <dlfcn.h>
#include <torch/version.h>

#include <climits>
#include <cstdlib>
#include <sstream>
#include <thread>

#include "ops/version.h"

namespace limoe::io {
namespace {

using SetThreadsFn = void (*)(int);

void* find_symbol(const char* name) { return dlsym(RTLD_DEFAULT, name); }

}  // namespace

void configure_threads(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  at::set_num_threads(threads);
  if (auto fn = reinterpret_cast<SetThreadsFn>(find_symbol("openblas_set_num_threads"))) fn(threads);
}

std::string blas_library_path() {
  void* sym = find_symbol("sgemm_");
  if (!sym) {
    // Force libtorch to resolve its BLAS (it is loaded lazily by nothing, but a tiny mm is cheap).
    (void)at::mm(at::ones({2, 2}), at::ones({2, 2}));
    sym = find_symbol("sgemm_");
  }
  if (!sym) return "";
  Dl_info info{};
  if (dladdr(sym, &info) == 0 || !info.dli_fname) return "";
  char resolved[PATH_MAX];
  if (realpath(info.dli_fname, resolved)) return resolved;
  return info.dli_fname;
}

bool blas_is_openblas() {
  if (find_symbol("openblas_get_config")) return true;
  return blas_library_path().find("openblas") != std::string::npos;
}

std::string runtime_summary() {
  std::ostringstream os;
  os << "limoe " << LIMOE_VERSION_STRING << "\n";
  os << "liblimoe_ops " << limoe::ops::library_version() << "\n";
  os << "libtorch " << TORCH_VERSION << "\n";
  os << "blas " << (blas_is_openblas() ? "OpenBLAS" : "reference (SLOW)") << " (" << blas_library_path()
     << ")\n";
  const char* wait = std::getenv("OMP_WAIT_POLICY");
  os << "threads aten=" << at::get_num_threads() << " openmp wait policy " << (wait ? wait : "default (spin)") << "\n";
  return os.str();
}

}  // namespace limoe::io
