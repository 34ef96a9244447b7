# libFuzzer targets for every reader of outside bytes (docs/reliability.md section 8). A project of
# its own, so the normal build never needs clang: scripts/fuzz.sh configures it into build-fuzz/
# with clang++ and builds one target. Each target compiles only the reader sources it fuzzes,
# instrumented with -fsanitize=fuzzer-no-link,address,undefined; LibTorch is linked uninstrumented.
cmake_minimum_required(VERSION 3.20)
project(limoe_fuzz CXX)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "fuzz/: configure with CMAKE_CXX_COMPILER=clang++ (libFuzzer is clang's)")
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(LIMOE_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)

find_package(Torch REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

set(LIMOE_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g -O1)

# One static library per group of reader sources, instrumented like the targets.
function(limoe_fuzz_library name)
  add_library(${name} STATIC ${ARGN})
  target_include_directories(${name} PUBLIC ${LIMOE_ROOT})
  target_compile_options(${name} PRIVATE ${LIMOE_FUZZ_FLAGS})
  target_link_libraries(${name} PUBLIC torch nlohmann_json::nlohmann_json)
endfunction()

limoe_fuzz_library(readers_data
  ${LIMOE_ROOT}/limoe/data/file_bytes.cc
  ${LIMOE_ROOT}/limoe/data/point_file.cc
  ${LIMOE_ROOT}/limoe/data/kitti_calib.cc
  ${LIMOE_ROOT}/limoe/data/json_records.cc
  ${LIMOE_ROOT}/limoe/data/nuscenes_tables.cc
  ${LIMOE_ROOT}/limoe/data/rigid_transform.cc
  ${LIMOE_ROOT}/limoe/data/point_columns.cc
  ${LIMOE_ROOT}/limoe/data/pcd_reader.cc
  ${LIMOE_ROOT}/limoe/data/ply_reader.cc
  ${LIMOE_ROOT}/limoe/data/npy_reader.cc)
limoe_fuzz_library(readers_config
  ${LIMOE_ROOT}/limoe/io/atomic_file.cc
  ${LIMOE_ROOT}/limoe/config/config.cc)
limoe_fuzz_library(readers_pth
  ${LIMOE_ROOT}/limoe/io/pth/pickle_value.cc
  ${LIMOE_ROOT}/limoe/io/pth/pickler.cc
  ${LIMOE_ROOT}/limoe/io/pth/unpickler.cc
  ${LIMOE_ROOT}/limoe/io/pth/pth_file.cc
  ${LIMOE_ROOT}/limoe/io/pth/pth_fuzz.cc
  ${LIMOE_ROOT}/limoe/io/pth/zip_directory.cc
  ${LIMOE_ROOT}/limoe/io/pth/torch_archive_check.cc
  ${LIMOE_ROOT}/limoe/io/pth/script_object.cc)
limoe_fuzz_library(readers_checkpoint
  ${LIMOE_ROOT}/limoe/io/atomic_file.cc
  ${LIMOE_ROOT}/stages/engine/checkpoint.cc
  ${LIMOE_ROOT}/stages/engine/checkpoint_reader.cc
  ${LIMOE_ROOT}/stages/engine/optimizer_state.cc)
# The checkpoint reader reads the torch archive with the pth zip reader and pickle VM.
target_link_libraries(readers_checkpoint PUBLIC readers_pth)

function(limoe_fuzz_target name library)
  add_executable(${name} ${name}.cc fuzz_support.cc)
  target_compile_options(${name} PRIVATE ${LIMOE_FUZZ_FLAGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE ${library})
endfunction()

limoe_fuzz_target(fuzz_kitti_bin readers_data)
limoe_fuzz_target(fuzz_label readers_data)
limoe_fuzz_target(fuzz_kitti_calib readers_data)
limoe_fuzz_target(fuzz_nuscenes_tables readers_data)
limoe_fuzz_target(fuzz_pcd readers_data)
limoe_fuzz_target(fuzz_ply readers_data)
limoe_fuzz_target(fuzz_npy readers_data)
limoe_fuzz_target(fuzz_config readers_config)
limoe_fuzz_target(fuzz_checkpoint readers_checkpoint)
limoe_fuzz_target(fuzz_pth readers_pth)
