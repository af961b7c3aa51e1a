# fringe::studies: the studies the fringe command runs on rendered scenes with known truth, as
# libraries that return results and never print: the accuracy sweep of `fringe bench accuracy`
# (its OpenCV baselines, the Pareto front, the files it writes), the G^2 operator sweep, the
# synthetic calibration and its study, and DEM snapshots as scenes. Above pipeline (the plots):
# it links the renderer, which no measurement library but forces does.
fringe_library(studies
  SOURCES
    accuracy_sweep.cc
    accuracy_baselines.cc
    accuracy_report.cc
    pareto.cc
    g2_operator_sweep.cc
    synthetic_calibration.cc
    calibration_study.cc
    dem_scene.cc
  LINKS
    fringe::pipeline
    fringe::forces
    fringe::calibration
    fringe::synthetic
    fringe::imaging
    fringe::util
    opencv_imgproc
    opencv_imgcodecs)
