# fringe::imaging: image I/O and the per-image measurements. Links no other Fringe library.
fringe_library(imaging
  SOURCES
    atomic_file.cc
    image_buffer.cc
    image_io.cc
    json_reader.cc
    gradient_squared.cc
  LINKS
    opencv_core opencv_imgproc opencv_imgcodecs TIFF::TIFF nlohmann_json::nlohmann_json)

add_subdirectory(synthetic)
