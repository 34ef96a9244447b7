# The exported-model consumers. export_consumer links LibTorch and liblimoe_ops only (as a user's
# program would); export_write_fixture (links the library) writes the models and the native
# reference logits it checks. The Python consumer is tests/python/test_export.py.
#
# Standalone use (outside this tree), e.g. against an installed liblimoe_ops:
#   cmake -S tests/export -B build-consumer -DLIMOE_OPS_LIBRARY=/path/to/liblimoe_ops.so
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  cmake_minimum_required(VERSION 3.18)
  project(limoe_export_consumer CXX)
  set(CMAKE_CXX_STANDARD 17)
  find_package(Torch REQUIRED)
  set(LIMOE_OPS_LIBRARY "" CACHE FILEPATH "liblimoe_ops.so")
  add_executable(export_consumer consumer.cc)
  target_link_libraries(export_consumer PRIVATE torch -Wl,--no-as-needed ${LIMOE_OPS_LIBRARY} -Wl,--as-needed)
  return()
endif()

add_executable(export_consumer consumer.cc)
# --no-as-needed: nothing calls into liblimoe_ops directly, but its TORCH_LIBRARY registration must
# run before torch::jit::load resolves ops.limoe.* (docs/toolchain.md pitfall 4).
target_link_libraries(export_consumer PRIVATE torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed)
limoe_warnings(export_consumer)

add_executable(export_write_fixture write_fixture.cc)
target_link_libraries(export_write_fixture PRIVATE limoe_stages torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed)
target_include_directories(export_write_fixture PRIVATE ${PROJECT_SOURCE_DIR})
limoe_warnings(export_write_fixture)
limoe_use_torch_pch(export_write_fixture)
target_compile_options(export_write_fixture PRIVATE -fPIC)

set(LIMOE_EXPORT_FIXTURE_DIR ${CMAKE_CURRENT_BINARY_DIR}/fixture)
add_test(NAME export.write_fixture
  COMMAND export_write_fixture ${LIMOE_EXPORT_FIXTURE_DIR} ${PROJECT_SOURCE_DIR}
    ${LIMOE_FIXTURES_DIR}/mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin)
set_tests_properties(export.write_fixture PROPERTIES FIXTURES_SETUP limoe_export TIMEOUT 120)
add_test(NAME export.consumer_cpp COMMAND export_consumer ${LIMOE_EXPORT_FIXTURE_DIR})
set_tests_properties(export.consumer_cpp PROPERTIES FIXTURES_REQUIRED limoe_export TIMEOUT 120)
if(NOT LIMOE_HAVE_FIXTURES)  # the fixture scan is a real nuScenes sweep
  set_tests_properties(export.write_fixture export.consumer_cpp PROPERTIES DISABLED TRUE)
endif()

# The command line: --help, and a missing checkpoint is an error naming the file.
add_test(NAME export.cli_help COMMAND limoe_train export --help)
set_tests_properties(export.cli_help PROPERTIES PASS_REGULAR_EXPRESSION "--checkpoint" TIMEOUT 60)
add_test(NAME export.cli_missing_checkpoint
  COMMAND limoe_train export --checkpoint ${CMAKE_CURRENT_BINARY_DIR}/no_such.ckpt --out ${CMAKE_CURRENT_BINARY_DIR}/x.pt)
set_tests_properties(export.cli_missing_checkpoint PROPERTIES WILL_FAIL TRUE TIMEOUT 60)
add_test(NAME export.cli_missing_checkpoint_message
  COMMAND limoe_train export --checkpoint ${CMAKE_CURRENT_BINARY_DIR}/no_such.ckpt --out ${CMAKE_CURRENT_BINARY_DIR}/x.pt)
set_tests_properties(export.cli_missing_checkpoint_message PROPERTIES
  PASS_REGULAR_EXPRESSION "no_such.ckpt" TIMEOUT 60)
