# fringe::imaging: image I/O and the per-image measurements. Links fringe::util only.
fringe_library(imaging
  SOURCES
    circle_coverage.cc
    detection_stages.cc
    disk_finder.cc
    image_buffer.cc
    image_io.cc
    step_detector.cc
    gradient_squared.cc
    grain_g2.cc
    orientation.cc
  LINKS
    fringe::util opencv_core opencv_imgproc opencv_imgcodecs TIFF::TIFF nlohmann_json::nlohmann_json)
# Camera raw and JPEG decoding are implementation details of image_io.cc: no header exposes
# LibRaw or libjpeg.
target_link_libraries(fringe_imaging PRIVATE PkgConfig::LIBRAW JPEG::JPEG)

add_subdirectory(synthetic)
