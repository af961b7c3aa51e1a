# Google Benchmark kernels; built with -DFRINGE_BENCHMARKS=ON, not run by CI's test step.
add_executable(fringe_benchmarks
  avalanche_benchmark.cc
  dem_import_benchmark.cc
  detect_benchmark.cc
  forces_benchmark.cc
  g2_benchmark.cc
  kernels_benchmark.cc
  orientation_benchmark.cc
  packing_benchmark.cc
  process_benchmark.cc
  render_benchmark.cc
  tracking_benchmark.cc)
target_link_libraries(fringe_benchmarks PRIVATE fringe::synthetic benchmark::benchmark fringe_options
                      fringe_executable_options)
target_link_libraries(fringe_benchmarks PRIVATE fringe::tracking)
target_include_directories(fringe_benchmarks PRIVATE ${PROJECT_SOURCE_DIR})
# kernels_benchmark.cc and detect_benchmark.cc time the baselines of fringe bench accuracy
# (studies/accuracy_baselines.h); the reference scenes are in fringe::synthetic
# (imaging/synthetic/reference_scenes.h).
target_link_libraries(fringe_benchmarks PRIVATE fringe::studies)
# avalanche_benchmark.cc: the whole avalanche analysis of an 8000-step run.
target_link_libraries(fringe_benchmarks PRIVATE fringe::avalanche)
# process_benchmark.cc: the detection stage of fringe process on full frames.
target_link_libraries(fringe_benchmarks PRIVATE fringe::pipeline fringe::synthetic)
# forces_benchmark.cc: contact forces per grain.
target_link_libraries(fringe_benchmarks PRIVATE fringe::forces)
# dem_import_benchmark.cc: fringe import dem of 8000 snapshots x 1000 atoms.
target_link_libraries(fringe_benchmarks PRIVATE ZLIB::ZLIB)
