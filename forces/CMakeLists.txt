# fringe::forces: contact forces from the fringes, the renderer run backwards. Its forward model
# is the renderer's own stress and intensity code, so it is the one measurement library that
# links fringe::synthetic (never a second, approximate copy of the model).
fringe_library(forces
  SOURCES
    contact_forces.cc
    scene_guess.cc
  LINKS
    fringe::synthetic fringe::imaging Eigen3::Eigen opencv_imgproc nlohmann_json::nlohmann_json
    Threads::Threads)
