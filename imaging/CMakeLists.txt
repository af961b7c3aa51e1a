# fringe::imaging: image I/O and the per-image measurements. Links no other Fringe library.
fringe_library(imaging
  SOURCES
    atomic_file.cc
    circle_coverage.cc
    csv_table.cc
    detection_stages.cc
    disk_finder.cc
    image_buffer.cc
    image_io.cc
    json_reader.cc
    option_util.cc
    step_detector.cc
    gradient_squared.cc
    grain_g2.cc
    orientation.cc
  LINKS
    opencv_core opencv_imgproc opencv_imgcodecs TIFF::TIFF nlohmann_json::nlohmann_json)
# Camera raw and JPEG decoding are implementation details of image_io.cc: no header exposes
# LibRaw or libjpeg.
target_link_libraries(fringe_imaging PRIVATE PkgConfig::LIBRAW JPEG::JPEG)

add_subdirectory(synthetic)
