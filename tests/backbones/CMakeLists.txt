# backbones_tests: sparse modules, the three nets (built from their base configs), image encoders.
limoe_add_test_binary(backbones_tests
  test_scene.cc
  test_param_counts.cc
  test_sparse_modules.cc
  test_nets.cc
  test_image_encoders.cc
  test_views.cc
  test_overfit.cc
  test_inference_path.cc
  test_precision.cc
)
target_link_libraries(backbones_tests PRIVATE limoe_backbones limoe_core)
limoe_use_torch_pch(backbones_tests)
# The shared PCH is built -fPIC (for static libraries); an executable gets -fPIE by default,
# which makes GCC reject the PCH. -fPIC comes later on the command line and wins.
target_compile_options(backbones_tests PRIVATE -fPIC)
