cmake_minimum_required(VERSION 3.22)
project(fringe VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FRINGE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FRINGE_WERROR "Treat compiler warnings as errors" OFF)
option(FRINGE_BENCHMARKS "Build the Google Benchmark kernels in bench/" OFF)
option(FRINGE_TESTS "Build the test suite" ON)
# libFuzzer targets for the readers of outside data in fuzz/; clang only. Every Fringe source is
# then compiled with the fuzzer's coverage hooks and ASan + UBSan (cmake/CompilerOptions.cmake).
option(FRINGE_FUZZ "Build the libFuzzer targets in fuzz/ (clang, ASan + UBSan)" OFF)

include(cmake/Dependencies.cmake)
include(cmake/CompilerOptions.cmake)

# Layers, bottom up; a library links only what is below it (README.md, "Architecture"):
#   util -> imaging -> imaging/synthetic, calibration -> tracking, forces -> pipeline -> studies
#   -> apps.
# forces/ is the one measurement library that links imaging/synthetic (its forward model is the
# renderer's). avalanche/ links only util: it reads plain per-step tables, so simulations feed
# it as the images do. pipeline/ joins tracking, forces, calibration and avalanche. studies/ holds
# the studies on rendered scenes (accuracy and operator sweeps, synthetic calibration).
add_subdirectory(util)
add_subdirectory(imaging)
add_subdirectory(calibration)
add_subdirectory(tracking)
add_subdirectory(forces)
add_subdirectory(avalanche)
add_subdirectory(pipeline)
add_subdirectory(studies)
add_subdirectory(apps)

if(FRINGE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FRINGE_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(FRINGE_FUZZ)
  add_subdirectory(fuzz)
endif()
