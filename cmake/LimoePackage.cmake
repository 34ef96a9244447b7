# The installed CMake package: `find_package(limoe)` gives the target limoe::limoe (all four
# libraries, their dependencies and the headers under <prefix>/include/limoe). Included last by
# the top-level CMakeLists.txt, once every library target exists.
include(CMakePackageConfigHelpers)

# The umbrella target users link. The ops library is kept in DT_NEEDED even when the user calls
# none of its symbols directly (e.g. only torch::jit::load of an exported model), so that its
# TORCH_LIBRARY registration runs (docs/toolchain.md pitfall 4).
add_library(limoe INTERFACE)
target_link_libraries(limoe INTERFACE limoe_stages limoe_backbones limoe_core
  -Wl,--no-as-needed limoe_ops -Wl,--as-needed)
# Headers install under include/limoe/<folder>/; the libraries' own includes read "ops/...",
# "limoe/...", so both include/ (for <limoe/ops/ops.h>) and include/limoe are on the path.
target_include_directories(limoe INTERFACE
  $<INSTALL_INTERFACE:include>
  $<INSTALL_INTERFACE:include/limoe>)
add_library(limoe::limoe ALIAS limoe)

install(TARGETS limoe limoe_ops limoe_core limoe_backbones limoe_stages
  EXPORT limoeTargets
  LIBRARY DESTINATION lib
  ARCHIVE DESTINATION lib
  RUNTIME DESTINATION bin
  INCLUDES DESTINATION include/limoe)
foreach(folder ops limoe backbones stages)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${folder}/ DESTINATION include/limoe/${folder}
    FILES_MATCHING PATTERN "*.h")
endforeach()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/configs/ DESTINATION share/limoe/configs)
install(EXPORT limoeTargets NAMESPACE limoe:: DESTINATION lib/cmake/limoe)

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/limoeConfig.cmake.in
  ${PROJECT_BINARY_DIR}/limoeConfig.cmake INSTALL_DESTINATION lib/cmake/limoe)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/limoeConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/limoeConfig.cmake ${PROJECT_BINARY_DIR}/limoeConfigVersion.cmake
  DESTINATION lib/cmake/limoe)
