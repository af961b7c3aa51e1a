# Google Benchmark kernels; built with -DFRINGE_BENCHMARKS=ON, not run by CI's test step.
add_executable(fringe_benchmarks
  bench_scenes.cc
  detect_benchmark.cc
  g2_benchmark.cc
  orientation_benchmark.cc
  packing_benchmark.cc
  render_benchmark.cc)
target_link_libraries(fringe_benchmarks PRIVATE fringe::synthetic benchmark::benchmark fringe_options)
target_include_directories(fringe_benchmarks PRIVATE ${PROJECT_SOURCE_DIR})
