# fringe::synthetic: scenes, the photoelastic renderer and the scene generators. Built on
# imaging's I/O; no measurement code links it but forces/ (its forward model is the renderer;
# tests and apps link it too).
fringe_library(synthetic
  SOURCES
    scene.cc
    disk_stress.cc
    polarized_model.cc
    effects.cc
    renderer.cc
    truth.cc
    packing.cc
    calibration_scenes.cc
    sequence.cc
    crowded_frame.cc
    reference_scenes.cc
  LINKS
    fringe::imaging Eigen3::Eigen)
