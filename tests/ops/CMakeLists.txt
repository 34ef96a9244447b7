# ops_tests: liblimoe_ops against independent references (slow loops, dense convolution, the
# formulas of docs/architecture.md §4-5), gradients vs central differences, determinism, errors.
limoe_add_test_binary(ops_tests
  test_registration.cc
  test_voxelize.cc
  test_range_project.cc
  test_scatter.cc
  test_devoxelize.cc
  test_hash.cc
  test_kernel_map.cc
  test_sparse_conv.cc
  test_tile_gemm.cc
  test_dense_linear.cc
)
