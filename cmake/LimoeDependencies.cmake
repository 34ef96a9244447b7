# Finds every dependency once (all from Debian packages; see scripts/install_deps.sh).
find_package(Torch REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs ximgproc)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)

# ATen's at::parallel_for is a header template around `#pragma omp parallel`: compiled without
# -fopenmp it silently runs on one thread (measured: 2 threads gave cpu/wall 1.00 in every op).
# Debian's Torch target does not add the flag, so every target that uses torch gets it here,
# the shared PCH included (its flags must match the TUs that reuse it). The same libgomp as
# libtorch's is linked.
set_property(TARGET torch APPEND PROPERTY INTERFACE_LINK_LIBRARIES OpenMP::OpenMP_CXX)

# Torch's imported target does not mark its include dirs SYSTEM for all generators; force it so
# our -Werror never trips on torch headers.
get_target_property(_torch_inc torch INTERFACE_INCLUDE_DIRECTORIES)
if(_torch_inc)
  set_target_properties(torch PROPERTIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${_torch_inc}")
endif()

# One precompiled header with <torch/torch.h> for the folders that hold nn modules
# (backbones, stages, tools, their tests). Other targets REUSE_FROM it when their flags match.
add_library(limoe_torch_pch STATIC ${CMAKE_CURRENT_LIST_DIR}/pch_anchor.cc)
target_link_libraries(limoe_torch_pch PUBLIC torch)
target_precompile_headers(limoe_torch_pch PRIVATE <torch/torch.h>)

# limoe_use_torch_pch(target): reuse the one torch PCH (building a 570 MB PCH per target would
# cost more than it saves). -Winvalid-pch tells us when flags drift and the PCH is ignored.
function(limoe_use_torch_pch target)
  target_precompile_headers(${target} REUSE_FROM limoe_torch_pch)
  target_compile_options(${target} PRIVATE -Winvalid-pch)
endfunction()
