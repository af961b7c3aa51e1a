# fringe::imaging: image I/O and the per-image measurements. Links fringe::util only.
fringe_library(imaging
  SOURCES
    circle_coverage.cc
    codecs/bmp_codec.cc
    codecs/codec.cc
    codecs/jpeg_codec.cc
    codecs/opencv_codec.cc
    codecs/png_codec.cc
    codecs/raw_codec.cc
    codecs/tiff_codec.cc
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
# Camera raw and JPEG decoding are implementation details of codecs/raw_codec.cc and
# codecs/jpeg_codec.cc: no header, public or internal, exposes LibRaw or libjpeg.
target_link_libraries(fringe_imaging PRIVATE PkgConfig::LIBRAW JPEG::JPEG)

add_subdirectory(synthetic)
