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
  synth_packing_command.cc
  synth_render_command.cc
  synth_render_sequence_command.cc
  synth_sequence_command.cc
  synth_scene_command.cc
  track_command.cc
  bench_command.cc)
target_link_libraries(fringe PRIVATE fringe::studies fringe::pipeline)
target_link_libraries(fringe PRIVATE fringe::forces fringe::tracking fringe::calibration fringe::synthetic fringe::imaging
                      CLI11::CLI11 fringe_options fringe_executable_options)
target_link_libraries(fringe PRIVATE fringe::avalanche opencv_imgproc opencv_imgcodecs)
target_compile_definitions(fringe PRIVATE FRINGE_VERSION="${PROJECT_VERSION}")
