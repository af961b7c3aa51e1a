# Google Benchmark kernels; built with -DFRINGE_BENCHMARKS=ON, not run by CI's test step.
add_executable(fringe_benchmarks render_benchmark.cc packing_benchmark.cc)
target_link_libraries(fringe_benchmarks PRIVATE fringe::synthetic benchmark::benchmark fringe_options)
