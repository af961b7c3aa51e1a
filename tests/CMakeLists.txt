include(GoogleTest)

# Shared test helpers: temporary directories, scene builders, image comparison.
add_library(fringe_testing testing/test_util.cc)
target_include_directories(fringe_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fringe_testing PUBLIC fringe::synthetic fringe::imaging GTest::gtest
                      PRIVATE fringe_options)
target_compile_definitions(fringe_testing PUBLIC
  FRINGE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  FRINGE_SAMPLES_DIR="${PROJECT_SOURCE_DIR}/samples")

# fringe_test(name source...): one gtest binary, its cases registered with CTest.
function(fringe_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE fringe_testing GTest::gtest_main fringe_options)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

fringe_test(imaging_test
  imaging/atomic_file_test.cc
  imaging/circle_coverage_test.cc
  imaging/disk_finder_test.cc
  imaging/image_io_test.cc
  imaging/json_reader_test.cc
  imaging/step_detector_test.cc
  imaging/gradient_squared_test.cc
  imaging/grain_g2_test.cc
  imaging/orientation_test.cc)

fringe_test(synthetic_test
  imaging/synthetic/scene_test.cc
  imaging/synthetic/disk_stress_test.cc
  imaging/synthetic/effects_test.cc
  imaging/synthetic/renderer_test.cc
  imaging/synthetic/packing_test.cc)

fringe_test(apps_test apps/cli_test.cc)
add_dependencies(apps_test fringe)
target_compile_definitions(apps_test PRIVATE FRINGE_BINARY="$<TARGET_FILE:fringe>")
