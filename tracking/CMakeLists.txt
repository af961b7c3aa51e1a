# fringe::tracking: linking grains across shear steps, contacts and coordination, and the DEM
# import. Built on imaging (grain tables) and util (JSON, CSV, atomic files); no synthetic code.
fringe_library(tracking
  SOURCES
    experiment.cc
    experiment_pattern.cc
    affine.cc
    point_grid.cc
    assignment.cc
    linker.cc
    contacts.cc
    coordination.cc
    tracker.cc
    tables.cc
    dem_dump.cc
    dem_import.cc
  LINKS
    fringe::imaging
    ZLIB::ZLIB)
