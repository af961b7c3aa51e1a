# The one `fringe` binary. Each subcommand lives in its own file as Run<Name>(argc, argv).
add_executable(fringe
  fringe_main.cc
  command_util.cc
  detect_command.cc
  overlay.cc
  synth_packing_command.cc
  synth_render_command.cc)
target_link_libraries(fringe PRIVATE fringe::synthetic fringe::imaging CLI11::CLI11 fringe_options)
target_compile_definitions(fringe PRIVATE FRINGE_VERSION="${PROJECT_VERSION}")
