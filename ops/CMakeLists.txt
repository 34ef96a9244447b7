# liblimoe_ops: the torch.ops.limoe.* kernels (shared, so Python can torch.ops.load_library it).
# Owner: ops issue. Explicit source list; kernels include <ATen/ATen.h> and <torch/library.h> only.
# Layout (docs/style.md): <op>.cc = schema + dispatcher wrapper, cpu/ = CPU kernels, autograd/ =
# Autograd kernels, hash/ = plain C++ coordinate hashing.
add_library(limoe_ops SHARED
  version.cc
  library.cc
  voxelize.cc
  range_project.cc
  frnet_range.cc
  scatter_reduce.cc
  segment_mean.cc
  devoxelize.cc
  kernel_map.cc
  sparse_conv.cc
  dense_linear.cc
  hash/coord_hash.cc
  hash/sort_keys.cc
  cpu/checks.cc
  cpu/coord_table.cc
  cpu/scratch.cc
  cpu/segments.cc
  cpu/tile_gemm.cc
  cpu/tile_gemm_avx2.cc
  cpu/tile_gemm_avx512.cc
  cpu/tile_gemm_bf16.cc
  cpu/voxelize_kernel.cc
  cpu/range_project_kernel.cc
  cpu/frnet_range_kernel.cc
  cpu/scatter_reduce_kernel.cc
  cpu/segment_mean_kernel.cc
  cpu/devoxelize_kernel.cc
  cpu/kernel_map_kernel.cc
  cpu/sparse_conv_kernel.cc
  cpu/dense_linear_kernel.cc
  autograd/scatter_reduce_autograd.cc
  autograd/segment_mean_autograd.cc
  autograd/devoxelize_autograd.cc
  autograd/sparse_conv_autograd.cc
  autograd/dense_linear_autograd.cc
)
# Only these TUs are built for wider ISAs; they include no torch header and run only when the CPU
# reports the features (cpu/tile_gemm.cc asks cpuid at the first use; LIMOE_ISA can force one).
set_source_files_properties(cpu/tile_gemm_avx2.cc PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(cpu/tile_gemm_avx512.cc PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx512bw;-mavx512vl")
set_source_files_properties(cpu/tile_gemm_bf16.cc PROPERTIES COMPILE_OPTIONS
  "-mavx512f;-mavx512bw;-mavx512vl;-mavx512bf16")
target_include_directories(limoe_ops PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include>)
# OpenMP explicitly too, so that the installed package carries it (cmake/limoeConfig.cmake.in).
target_link_libraries(limoe_ops PUBLIC torch OpenMP::OpenMP_CXX)
target_compile_definitions(limoe_ops PRIVATE LIMOE_VERSION_STRING="${PROJECT_VERSION}")
limoe_warnings(limoe_ops)
