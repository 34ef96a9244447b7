# find_package(limoe): install this build into a scratch prefix and build a consumer against it.
add_test(NAME package.find_package_consumer
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.sh ${PROJECT_BINARY_DIR}
          ${PROJECT_BINARY_DIR}/test_scratch/package ${CMAKE_CURRENT_SOURCE_DIR}/consumer)
# RUN_SERIAL: it installs the whole build tree and compiles a torch TU; alone it is not racing
# other tests for the build folder or the cores (one unexplained failure under ctest -j2).
set_tests_properties(package.find_package_consumer PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE
  PASS_REGULAR_EXPRESSION "logits 500x5 finite 1")
