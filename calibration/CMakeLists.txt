# fringe::calibration: G^2 -> pressure fits, their uncertainty and valid range, and applying them
# to a step's grains. Links imaging (grain records) and util (JSON, CSV), nothing above them.
fringe_library(calibration
  SOURCES
    calibration.cc
    calibration_data.cc
  LINKS
    fringe::imaging
    Eigen3::Eigen)
