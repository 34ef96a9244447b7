// The one TORCH_LIBRARY(limoe, ...) block; every op adds its schema with TORCH_LIBRARY_FRAGMENT
// in its own ops/<op>.cc, so this file only holds what belongs to the library as a whole.
#include <torch/library.h>

#include "ops/version.h"

namespace limoe::ops {
namespace {

std::string library_version_op() { return library_version(); }

}  // namespace

TORCH_LIBRARY(limoe, m) { m.def("library_version() -> str", &library_version_op); }

}  // namespace limoe::ops
