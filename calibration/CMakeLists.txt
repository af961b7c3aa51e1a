#fringe::calibration : G ^ 2->pressure fits, their uncertainty and valid range, and applying them
#to a step's grains. Links imaging (grain records, JSON, CSV) and nothing above it.
fringe_library(
    calibration SOURCES calibration.cc calibration_data.cc LINKS fringe::imaging Eigen3::Eigen)
