# fringe::avalanche: avalanche detection and statistics from plain per-step tables. Links no
# other Fringe library, so a simulation's tables feed it as well as the image pipeline's.
fringe_library(avalanche
  SOURCES
    analysis.cc
    global_avalanche.cc
    local_avalanche.cc
    models.cc
    power_law.cc
    shapes.cc
    table.cc
  LINKS
    Threads::Threads)
