# A downstream C++ project that uses an installed LiMoE-cpp through find_package(limoe) only.
cmake_minimum_required(VERSION 3.20)
project(limoe_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(limoe 0.1 REQUIRED)
add_executable(limoe_consumer main.cc)
target_link_libraries(limoe_consumer PRIVATE limoe::limoe)
