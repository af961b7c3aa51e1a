# Every external dependency is found here, once, with its minimum version, and exposed as the
# imported targets the rest of the build links: opencv_core, opencv_imgproc, opencv_imgcodecs,
# Eigen3::Eigen, TIFF::TIFF, JPEG::JPEG, PkgConfig::LIBRAW, nlohmann_json::nlohmann_json, CLI11::CLI11,
# GTest::gtest_main, benchmark::benchmark. All come from Debian packages (.ci/install-deps lists
# them).

# OpenCV 4.6: Debian ships its CMake config only in the full libopencv-dev meta package, which
# pulls in ~100 packages we do not use. We need three modules; import them from their -dev
# packages directly and fall back to the config when it is there.
find_package(OpenCV 4.6 QUIET COMPONENTS core imgproc imgcodecs)
if(NOT OpenCV_FOUND)
  find_path(OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  file(STRINGS "${OPENCV_INCLUDE_DIR}/opencv2/core/version.hpp" _cv_ver
       REGEX "#define CV_VERSION_(MAJOR|MINOR) ")
  string(REGEX REPLACE ".*MAJOR +([0-9]+).*" "\\1" _cv_major "${_cv_ver}")
  string(REGEX REPLACE ".*MINOR +([0-9]+).*" "\\1" _cv_minor "${_cv_ver}")
  if("${_cv_major}.${_cv_minor}" VERSION_LESS 4.6)
    message(FATAL_ERROR "OpenCV >= 4.6 required, found ${_cv_major}.${_cv_minor}")
  endif()
  foreach(_mod core imgproc imgcodecs)
    find_library(OPENCV_${_mod}_LIBRARY opencv_${_mod} REQUIRED)
    add_library(opencv_${_mod} UNKNOWN IMPORTED)
    set_target_properties(opencv_${_mod} PROPERTIES
      IMPORTED_LOCATION "${OPENCV_${_mod}_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${OPENCV_INCLUDE_DIR}")
  endforeach()
  set_property(TARGET opencv_imgproc PROPERTY INTERFACE_LINK_LIBRARIES opencv_core)
  set_property(TARGET opencv_imgcodecs PROPERTY INTERFACE_LINK_LIBRARIES opencv_imgproc opencv_core)
  message(STATUS "OpenCV ${_cv_major}.${_cv_minor}: ${OPENCV_INCLUDE_DIR}")
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TIFF 4.0 REQUIRED)
# libjpeg decodes JPEG for imaging/codecs/jpeg_codec.cc directly (not through cv::imdecode), so
# that a warning about corrupt data refuses the file instead of being printed. Debian's
# libjpeg-dev is libjpeg-turbo (62 API), the library OpenCV's own JPEG codec links; jpeg_codec.cc
# needs its JCS_EXT_BGR output and checks for it.
find_package(JPEG 62 REQUIRED)
# zlib reads gzip-compressed DEM dumps (tracking/dem_dump.cc); libtiff links it already.
find_package(ZLIB REQUIRED)
# LibRaw decodes camera raw files and DNG for imaging/codecs/raw_codec.cc: dozens of vendor
# formats, compressions and sensor layouts, kept up to date with new cameras. Decoding them is a
# large, well-kept library's job, not ours. The thread-safe build (libraw_r) is used; Debian ships
# pkg-config files only, no CMake config.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBRAW REQUIRED IMPORTED_TARGET libraw_r>=0.20)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 2.0 REQUIRED)
find_package(Threads REQUIRED)
if(FRINGE_TESTS)
  find_package(GTest 1.11 REQUIRED)
endif()
if(FRINGE_BENCHMARKS)
  find_package(benchmark 1.6 REQUIRED)
endif()
