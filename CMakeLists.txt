# LiMoE-cpp: top-level build. Folders are libraries; dependencies point one way:
# ops <- limoe <- backbones <- stages <- tools.
cmake_minimum_required(VERSION 3.20)
project(limoe VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(LIMOE_BUILD_TESTS "Build the test suite" ON)
option(LIMOE_WERROR "Treat warnings in our own code as errors" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(LimoeCompilerSettings)
include(LimoeDependencies)
include(LimoeUnity)

# Where the real sample scans live (docs/fixtures.md): -DLIMOE_FIXTURES_DIR=..., else the
# LIMOE_FIXTURES_DIR environment variable, else ../shared/fixtures beside the project. Tests that
# need them report SKIPPED (or Not Run) when the folder is absent; the tests read the environment
# variable again at run time.
if(DEFINED ENV{LIMOE_FIXTURES_DIR} AND NOT "$ENV{LIMOE_FIXTURES_DIR}" STREQUAL "")
  set(_limoe_fixtures_default "$ENV{LIMOE_FIXTURES_DIR}")
else()
  get_filename_component(_limoe_fixtures_default "${CMAKE_CURRENT_SOURCE_DIR}/../shared/fixtures" ABSOLUTE)
endif()
set(LIMOE_FIXTURES_DIR "${_limoe_fixtures_default}" CACHE PATH "Folder of the real sample scans")
if(EXISTS "${LIMOE_FIXTURES_DIR}")
  set(LIMOE_HAVE_FIXTURES ON)
else()
  set(LIMOE_HAVE_FIXTURES OFF)
  message(STATUS "limoe: no sample scans at ${LIMOE_FIXTURES_DIR}: the tests that read them are skipped "
                 "(set -DLIMOE_FIXTURES_DIR=<folder>, see docs/fixtures.md)")
endif()

add_subdirectory(ops)
add_subdirectory(limoe)
add_subdirectory(backbones)
add_subdirectory(stages)
add_subdirectory(tools)
add_subdirectory(bench)
# find_package(limoe) for C++ users: installed targets, headers, configs, package config.
include(LimoePackage)

if(LIMOE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Batch every target's sources into unity translation units (cmake/LimoeUnity.cmake).
limoe_unity_all(${PROJECT_SOURCE_DIR})
