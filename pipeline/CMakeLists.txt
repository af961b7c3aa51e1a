# fringe::pipeline: the run of an experiment without the command line. The per-step detection
# (resumable, shardable), the forces stage, the avalanche stage, the whole run (process), the
# forces fit of one image (forces_run), the calibration run and its report plot, the SLURM batch
# scripts, the HTML report, overlays, plots and progress. Above tracking, forces, calibration and
# avalanche; below studies/ and apps/: the fringe command, the studies, the benchmarks and later
# language bindings link it.
fringe_library(pipeline
  SOURCES
    step_runner.cc
    process.cc
    forces_run.cc
    calibrate.cc
    calibration_report.cc
    slurm.cc
    shards.cc
    forces_stage.cc
    avalanche_stage.cc
    overlay.cc
    progress.cc
    html_report.cc
    plot.cc
  LINKS
    fringe::forces
    fringe::tracking
    fringe::calibration
    fringe::avalanche
    fringe::imaging
    opencv_imgproc
    opencv_imgcodecs)
target_compile_definitions(fringe_pipeline PRIVATE FRINGE_VERSION="${PROJECT_VERSION}")
