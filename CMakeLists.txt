cmake_minimum_required(VERSION 3.25)
project(pdr VERSION 0.1.0 LANGUAGES CXX)

# Options default on only when pdr is the top-level project (spdlog's convention).
string(COMPARE EQUAL "${CMAKE_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}" PDR_TOP_LEVEL)
option(PDR_BUILD_TESTS "Build the GoogleTest suite" ${PDR_TOP_LEVEL})
option(PDR_BUILD_TOOLS "Build pdr-sim and the other tools" ${PDR_TOP_LEVEL})
option(PDR_BUILD_BENCH "Build the Google Benchmark programs" ${PDR_TOP_LEVEL})
option(PDR_WERROR "Treat warnings as errors" OFF)
option(PDR_BUILD_FUZZ "Build the libFuzzer harnesses (clang; tools/fuzz.sh)" OFF)
set(PDR_SANITIZER "" CACHE STRING "Sanitizer build: '', 'address;undefined' or 'thread'")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(cmake/pdr_warnings.cmake)

# Every dependency is a Debian 12 package (tools/install-deps.sh installs them).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)

add_subdirectory(src/common)
add_subdirectory(src/control)
add_subdirectory(src/analysis)
add_subdirectory(src/can)
add_subdirectory(src/canopen)
add_subdirectory(src/runtime)
add_subdirectory(src/plant)
add_subdirectory(src/config)
add_subdirectory(src/app)

if(PDR_BUILD_TOOLS)
  add_subdirectory(tools/offline_sim)
  add_subdirectory(tools/plant_emulator)
  add_subdirectory(tools/pdrctl)
endif()

if(PDR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(PDR_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

if(PDR_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# Install rules last: install(TARGETS) needs every target defined above.
include(cmake/pdr_install.cmake)
