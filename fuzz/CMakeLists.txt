# libFuzzer targets for every reader of outside data: FRINGE_FUZZ=ON, clang only
# (cmake/CompilerOptions.cmake adds the coverage hooks and ASan + UBSan to every target). Build
# them all with `cmake --build <dir> --target fringe_fuzz`: that builds only the libraries they
# link, not the fringe command, the tests or the benchmarks. fuzz/run.sh runs them.

# The scratch file and the expected-error rule every target shares.
add_library(fringe_fuzz_util STATIC fuzz_util.cc)
target_include_directories(fringe_fuzz_util PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fringe_fuzz_util PUBLIC nlohmann_json::nlohmann_json PRIVATE fringe_options)

add_custom_target(fringe_fuzz)

# fringe_fuzz_target(NAME LINKS ...): fuzz_NAME from fuzz_NAME.cc, with libFuzzer's main.
function(fringe_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "LINKS" ${ARGN})
  add_executable(fuzz_${name} fuzz_${name}.cc)
  target_link_libraries(fuzz_${name} PRIVATE ${ARG_LINKS} fringe_fuzz_util fringe_options)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fringe_fuzz fuzz_${name})
endfunction()

# Images: the libtiff path of imaging/image_io.
fringe_fuzz_target(tiff LINKS fringe::imaging)
# JSON loaders.
fringe_fuzz_target(scene LINKS fringe::synthetic)
fringe_fuzz_target(experiment LINKS fringe::tracking)
fringe_fuzz_target(calibration LINKS fringe::calibration)
fringe_fuzz_target(grains LINKS fringe::imaging)
fringe_fuzz_target(step_options LINKS fringe::imaging)
fringe_fuzz_target(avalanche_config LINKS fringe::pipeline)
fringe_fuzz_target(forces_config LINKS fringe::pipeline)
# CSV readers.
fringe_fuzz_target(csv_table LINKS fringe::imaging)
fringe_fuzz_target(calibration_pairs LINKS fringe::calibration)
fringe_fuzz_target(avalanche_table LINKS fringe::avalanche)
fringe_fuzz_target(dem_dump LINKS fringe::tracking)
fringe_fuzz_target(walls_csv LINKS fringe::tracking)
