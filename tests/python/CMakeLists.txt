# Python interop tests: Debian's python3-torch (/usr/bin/python3, not the pyenv python on PATH)
# loads liblimoe_ops with torch.ops.load_library and checks every op against pure-PyTorch
# references and torch.autograd.gradcheck. A missing torch is a failure, not a skip: python3-torch
# is a declared dependency (scripts/install_deps.sh).
if(DEFINED Python3_EXECUTABLE AND Python3_EXECUTABLE)
  set(_limoe_python "${Python3_EXECUTABLE}")
else()
  set(_limoe_python /usr/bin/python3)
endif()
set(LIMOE_TEST_PYTHON "${_limoe_python}" CACHE FILEPATH "Python with torch for tests/python")
add_test(NAME python.ops
  COMMAND ${LIMOE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_ops.py $<TARGET_FILE:limoe_ops>)
set_tests_properties(python.ops PROPERTIES TIMEOUT 600 ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
# --- export: the exported models from Python (fixture written by tests/export) ---
add_test(NAME python.export
  COMMAND ${LIMOE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_export.py $<TARGET_FILE:limoe_ops>
    ${PROJECT_BINARY_DIR}/tests/export/fixture)
set_tests_properties(python.export PROPERTIES FIXTURES_REQUIRED limoe_export TIMEOUT 120
  ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
# --- interop: upstream checkpoints in and out against the PyTorch reference in upstream/ ---
add_test(NAME python.interop
  COMMAND ${LIMOE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_interop.py $<TARGET_FILE:limoe_train>
    $<TARGET_FILE:limoe_ops> ${LIMOE_FIXTURES_DIR} ${PROJECT_BINARY_DIR}/test_scratch/interop)
set_tests_properties(python.interop PROPERTIES TIMEOUT 900 SKIP_RETURN_CODE 77
  ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;OMP_NUM_THREADS=2")
add_test(NAME python.upstream_reference
  COMMAND ${LIMOE_TEST_PYTHON} -m upstream.test_reference WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python.upstream_reference PROPERTIES TIMEOUT 600 ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
# --- pth interop: real torch.save / torch.load against the C++ reader and writer (pth_dump) ---
add_test(NAME python.pth_io
  COMMAND ${LIMOE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_pth_io.py $<TARGET_FILE:pth_dump>)
set_tests_properties(python.pth_io PROPERTIES TIMEOUT 600 ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
