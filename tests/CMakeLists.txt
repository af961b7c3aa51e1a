include(GoogleTest)

# Shared test helpers: temporary directories, scene builders, image comparison.
add_library(fringe_testing testing/test_util.cc testing/hostile.cc)
target_include_directories(fringe_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fringe_testing PUBLIC fringe::synthetic fringe::imaging GTest::gtest
                      PRIVATE fringe_options)
# The real test images (tests/data/README.md), laid out in the build folder at configure time:
# pepe's BMPs are kept packed in tests/data/pepe/test_circles.tar.gz, because raw pixel bytes can
# spell text, and the repository's text searches (tools/check_house.py) must not trip on them.
set(fringe_test_data "${CMAKE_CURRENT_BINARY_DIR}/data")
file(REMOVE_RECURSE "${fringe_test_data}")
file(COPY "${PROJECT_SOURCE_DIR}/tests/data/" DESTINATION "${fringe_test_data}")
file(ARCHIVE_EXTRACT INPUT "${PROJECT_SOURCE_DIR}/tests/data/pepe/test_circles.tar.gz"
     DESTINATION "${fringe_test_data}/pepe")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             "${PROJECT_SOURCE_DIR}/tests/data/pepe/test_circles.tar.gz")
target_compile_definitions(fringe_testing PUBLIC
  FRINGE_TEST_DATA_DIR="${fringe_test_data}"
  FRINGE_SAMPLES_DIR="${PROJECT_SOURCE_DIR}/samples")
target_compile_definitions(fringe_testing PRIVATE
  FRINGE_TEST_CACHE_DIR="${CMAKE_CURRENT_BINARY_DIR}/cache")

# The hostile-input corpus: a library that writes it (images, JSON, CSV), and
# fringe_hostile_corpus DIR that writes it for fuzzers and people. No GoogleTest in either.
add_library(fringe_hostile_corpus_lib hostile/image_corpus.cc hostile/text_corpus.cc)
target_include_directories(fringe_hostile_corpus_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fringe_hostile_corpus_lib PUBLIC fringe::imaging fringe::avalanche
                      fringe::calibration nlohmann_json::nlohmann_json
                      PRIVATE TIFF::TIFF opencv_imgcodecs opencv_imgproc fringe_options)
target_compile_definitions(fringe_hostile_corpus_lib PRIVATE
  FRINGE_SAMPLES_DIR="${PROJECT_SOURCE_DIR}/samples")
add_executable(fringe_hostile_corpus hostile/make_corpus_main.cc)
target_link_libraries(fringe_hostile_corpus PRIVATE fringe_hostile_corpus_lib fringe_options
                      fringe_executable_options)

# fringe_test(name source...): one gtest binary, its cases registered with CTest. CTest starts
# tests of a higher COST first; on a fresh build it has no timings of its own, so the binaries
# holding the minutes-long end-to-end cases say so (FRINGE_TEST_COST_<name>), and those start
# while the short ones fill the other core instead of running alone at the end.
set(FRINGE_TEST_COST_apps_test 100)
set(FRINGE_TEST_COST_forces_test 50)
function(fringe_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE fringe_testing GTest::gtest_main fringe_options
                        fringe_executable_options)
  set(cost 0)
  if(DEFINED FRINGE_TEST_COST_${name})
    set(cost ${FRINGE_TEST_COST_${name}})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 COST ${cost})
endfunction()

fringe_test(util_test
  util/atomic_file_test.cc
  util/content_hash_test.cc
  util/csv_table_test.cc
  util/file_lock_test.cc
  util/json_reader_test.cc
  util/numeric_table_test.cc
  util/option_util_test.cc)
target_link_libraries(util_test PRIVATE fringe::util)

fringe_test(imaging_test
  imaging/circle_coverage_test.cc
  imaging/detection_stages_test.cc
  imaging/disk_finder_test.cc
  imaging/darkfield_test.cc
  imaging/disk_finder_frames_test.cc
  imaging/image_io_test.cc
  imaging/raw_image_test.cc
  imaging/step_detector_test.cc
  imaging/step_presets_test.cc
  imaging/gradient_squared_test.cc
  imaging/grain_g2_test.cc
  imaging/orientation_test.cc)
# image_io_test.cc encodes JPEG layouts cv::imencode does not make (CMYK, YCCK, 4:4:4, ...) with
# libjpeg, and damages files with the hostile corpus's byte surgery.
target_link_libraries(imaging_test PRIVATE JPEG::JPEG fringe_hostile_corpus_lib)

fringe_test(synthetic_test
  imaging/synthetic/scene_test.cc
  imaging/synthetic/disk_stress_test.cc
  imaging/synthetic/effects_test.cc
  imaging/synthetic/polarized_model_test.cc
  imaging/synthetic/renderer_test.cc
  imaging/synthetic/packing_test.cc
  imaging/synthetic/sequence_test.cc
  imaging/synthetic/crowded_frame_test.cc)

fringe_test(forces_test forces/contact_forces_test.cc)
target_link_libraries(forces_test PRIVATE fringe::forces fringe::tracking)

fringe_test(calibration_test calibration/calibration_test.cc)
target_link_libraries(calibration_test PRIVATE fringe::calibration)

fringe_test(avalanche_test
  avalanche/analysis_test.cc
  avalanche/global_avalanche_test.cc
  avalanche/local_avalanche_test.cc
  avalanche/power_law_test.cc
  avalanche/shapes_test.cc
  avalanche/thresholds_test.cc)
target_link_libraries(avalanche_test PRIVATE fringe::avalanche)

fringe_test(tracking_test
  tracking/experiment_test.cc
  tracking/experiment_pattern_test.cc
  tracking/affine_test.cc
  tracking/assignment_test.cc
  tracking/contacts_test.cc
  tracking/tables_test.cc
  tracking/tracker_test.cc
  tracking/dem_import_test.cc)
target_link_libraries(tracking_test PRIVATE fringe::tracking fringe::avalanche ZLIB::ZLIB)

fringe_test(studies_test
  studies/accuracy_sweep_test.cc
  studies/g2_operator_sweep_test.cc
  studies/pareto_test.cc)
target_link_libraries(studies_test PRIVATE fringe::studies)

fringe_test(apps_test apps/cli_test.cc apps/bench_cli_test.cc
  apps/calibrate_cli_test.cc apps/process_cli_test.cc apps/process_e2e_test.cc
  apps/track_cli_test.cc apps/avalanches_cli_test.cc apps/forces_cli_test.cc
  apps/dem_cli_test.cc apps/process_shards_test.cc apps/slurm_cli_test.cc apps/slurm_e2e_test.cc
  apps/failing_disk_test.cc apps/hostile_images_test.cc apps/hostile_text_test.cc
  apps/avalanche_presets_e2e_test.cc)
target_link_libraries(apps_test PRIVATE fringe::avalanche fringe::tracking)
target_link_libraries(apps_test PRIVATE fringe_hostile_corpus_lib)
target_link_libraries(apps_test PRIVATE fringe::studies fringe::pipeline)
add_dependencies(apps_test fringe)
target_compile_definitions(apps_test PRIVATE FRINGE_BINARY="$<TARGET_FILE:fringe>"
  FRINGE_LOCAL_SLURM="${PROJECT_SOURCE_DIR}/tests/cluster/local_slurm.sh")

# The pipeline called as a library, not through the command line: the run of an experiment and
# its stages, shards, SLURM scripts, the forces fit of one image and the calibration run. The
# fringe binary renders the small sequence the process tests share (testing::RenderSmallSequence)
# and is what the SLURM scripts name.
fringe_test(pipeline_test
  pipeline/avalanche_stage_test.cc
  pipeline/calibrate_test.cc
  pipeline/forces_run_test.cc
  pipeline/process_test.cc
  pipeline/shards_test.cc
  pipeline/slurm_test.cc
  pipeline/step_runner_test.cc)
target_link_libraries(pipeline_test PRIVATE fringe::pipeline fringe::avalanche)
add_dependencies(pipeline_test fringe)
target_compile_definitions(pipeline_test PRIVATE FRINGE_BINARY="$<TARGET_FILE:fringe>")

# The house rules (tools/check_house.py): the repository stands alone and names no work tracker,
# the README stays a user's page, apps/ stays thin, and functions stay readable in length.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME HouseRules COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tools/check_house.py)
