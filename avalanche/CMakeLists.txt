# fringe::avalanche: avalanche detection and statistics from plain per-step tables. Links only the
# floor, fringe::util (its tables, JSON and option errors), and no image code, so a simulation's
# tables feed it as well as the image pipeline's.
fringe_library(avalanche
  SOURCES
    analysis.cc
    config_json.cc
    global_avalanche.cc
    local_avalanche.cc
    models.cc
    power_law.cc
    shapes.cc
  LINKS
    fringe::util
    Threads::Threads)
