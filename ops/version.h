// Version of liblimoe_ops; calling it from an executable also keeps the linker from dropping the
// library (its TORCH_LIBRARY registration runs only if the .so is loaded).
// Not for: op registration (each op registers itself in its own .cc).
#pragma once

#include <string>

namespace limoe::ops {

// "MAJOR.MINOR.PATCH" of the ops library as built.
std::string library_version();

}  // namespace limoe::ops
