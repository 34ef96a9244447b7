# liblimoe_ops: the torch.ops.limoe.* kernels (shared, so Python can torch.ops.load_library it).
# Owner: ops issue. Explicit source list; kernels include <ATen/ATen.h> and <torch/library.h> only.
add_library(limoe_ops SHARED
  version.cc
)
target_include_directories(limoe_ops PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(limoe_ops PUBLIC torch)
target_compile_definitions(limoe_ops PRIVATE LIMOE_VERSION_STRING="${PROJECT_VERSION}")
limoe_warnings(limoe_ops)
