# Warning and sanitizer flags applied to every Fringe target through fringe_options.
add_library(fringe_options INTERFACE)
target_compile_options(fringe_options INTERFACE -Wall -Wextra -Wpedantic)
if(FRINGE_WERROR)
  target_compile_options(fringe_options INTERFACE -Werror)
endif()
if(FRINGE_SANITIZE)
  target_compile_options(fringe_options INTERFACE -fsanitize=address,undefined
                                                  -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(fringe_options INTERFACE -fsanitize=address,undefined)
  # Position-dependent executables: a sanitized binary carries ~10^6 relative relocations (its
  # instrumented globals and vtables), which a PIE resolves at every start. The suite starts the
  # fringe command hundreds of times and a test binary once a test: a start fell from 0.54 to
  # 0.38 s here.
  target_compile_options(fringe_options INTERFACE -fno-pie)
  target_link_options(fringe_options INTERFACE -no-pie)
endif()

# FRINGE_FUZZ: every target (the system libraries aside) gets libFuzzer's coverage hooks
# (fuzzer-no-link: the fuzz executables alone link the fuzzer's main, fuzz/CMakeLists.txt) and
# ASan + UBSan, so that a bug inside a library is both found and reported where it happens.
if(FRINGE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FRINGE_FUZZ=ON needs clang (libFuzzer), but the C++ compiler is "
                        "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER}: configure a separate "
                        "build folder with -DCMAKE_CXX_COMPILER=clang++ (CMakePresets.json, "
                        "preset \"fuzz\")")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# Extra compile flags for the executables only (the fringe command, the test and benchmark
# binaries), after the build type's. The test preset (CMakePresets.json) sets -O0: that code is
# mostly CLI11, GoogleTest and JSON templates, slow to optimise under the sanitizers and not where
# the time goes, while the libraries, which do the work, keep the build type's -O1.
set(FRINGE_EXECUTABLE_FLAGS "" CACHE STRING "Extra compile flags for the executables only")
add_library(fringe_executable_options INTERFACE)
separate_arguments(fringe_executable_flags UNIX_COMMAND "${FRINGE_EXECUTABLE_FLAGS}")
target_compile_options(fringe_executable_options INTERFACE ${fringe_executable_flags})

# fringe_library(NAME folder SOURCES ... LINKS ...): one library target per folder, aliased
# fringe::NAME, with the repository root on its include path (#include "imaging/image_io.h").
function(fringe_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINKS" ${ARGN})
  add_library(fringe_${name} ${ARG_SOURCES})
  add_library(fringe::${name} ALIAS fringe_${name})
  target_include_directories(fringe_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(fringe_${name} PUBLIC ${ARG_LINKS} PRIVATE fringe_options)
endfunction()
