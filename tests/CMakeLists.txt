# Tests mirror the source tree; one Catch2 executable per folder keeps links few.
find_package(Catch2 2 REQUIRED)
include(Catch)

# Common test support (fixture paths, tolerances, references) shared by all test binaries.
add_library(limoe_test_support STATIC support/test_main.cc support/fixtures.cc)
target_include_directories(limoe_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(limoe_test_support PUBLIC Catch2::Catch2 torch)
target_compile_definitions(limoe_test_support PRIVATE
  LIMOE_FIXTURES_DIR="${LIMOE_FIXTURES_DIR}"
  LIMOE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  LIMOE_BINARY_DIR="${PROJECT_BINARY_DIR}")
limoe_warnings(limoe_test_support)

# limoe_add_test_binary(name sources...): one Catch2 binary, registered with ctest per TEST_CASE.
function(limoe_add_test_binary name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE limoe_test_support torch
    -Wl,--no-as-needed limoe_ops -Wl,--as-needed)
  limoe_warnings(${name})
  # Unity batches (cmake/LimoeUnity.cmake): glog's CHECK first, so Catch2's wins in every file.
  set_property(TARGET ${name} PROPERTY LIMOE_UNITY_PRELUDE "#include <c10/util/Logging.h>\n")
  # Exit code 77: a test that needs the real sample scans found no fixtures folder (SKIPPED).
  catch_discover_tests(${name} WORKING_DIRECTORY ${PROJECT_BINARY_DIR} PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
endfunction()

add_subdirectory(limoe)
add_subdirectory(ops)
add_subdirectory(backbones)
add_subdirectory(tools)
add_subdirectory(stages)
add_subdirectory(python)
add_subdirectory(package)
add_subdirectory(export)
