# The one `fringe` binary. Each subcommand lives in its own file as Run<Name>(argc, argv).
add_executable(fringe
  fringe_main.cc
  avalanches_command.cc
  calibrate_command.cc
  calibration_study_command.cc
  command_util.cc
  detect_command.cc
  forces_command.cc
  import_command.cc
  manifest_command.cc
  process_command.cc
  report_command.cc
  slurm_command.cc
  synthetic_calibration.cc
  synth_packing_command.cc
  synth_render_command.cc
  synth_render_sequence_command.cc
  synth_sequence_command.cc
  synth_scene_command.cc
  dem_scene.cc
  track_command.cc)
target_link_libraries(fringe PRIVATE fringe::pipeline)
target_link_libraries(fringe PRIVATE fringe::forces fringe::tracking fringe::calibration fringe::synthetic fringe::imaging
                      CLI11::CLI11 fringe_options fringe_executable_options)

# fringe bench accuracy: the sweep, its baselines and the Pareto front (tests and bench link it).
# Its forces stage times fringe::forces.
add_library(fringe_accuracy accuracy_sweep.cc accuracy_baselines.cc pareto.cc g2_operator_sweep.cc)
target_include_directories(fringe_accuracy PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fringe_accuracy PUBLIC fringe::pipeline fringe::synthetic fringe::imaging opencv_imgproc
                      PRIVATE fringe::forces fringe_options)
target_sources(fringe PRIVATE bench_command.cc)
target_link_libraries(fringe PRIVATE fringe_accuracy)
target_link_libraries(fringe PRIVATE fringe::avalanche opencv_imgproc opencv_imgcodecs)
target_compile_definitions(fringe PRIVATE FRINGE_VERSION="${PROJECT_VERSION}")
