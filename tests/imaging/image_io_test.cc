#include "imaging/image_io.h"

#include <gtest/gtest.h>
#include <tiffio.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <limits>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/hostile/image_corpus.h"
#include "tests/testing/test_util.h"

// After <cstdio>: jpeglib.h uses FILE and size_t without declaring them.
#include <jpeglib.h>

namespace fringe {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Helpers.

using testing::Slurp;
using testing::Spit;
using testing::TempDir;

// Cuts the file at `path` to `fraction` of its length.
void Truncate(const std::string& path, double fraction) {
  const auto size = fs::file_size(path);
  fs::resize_file(path, static_cast<uintmax_t>(static_cast<double>(size) * fraction));
}

std::vector<std::string> Entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) {
    names.push_back(entry.path().filename().string());
  }
  return names;
}

// A deterministic image of `type` with uniform samples over the full range of the depth. Floats
// are uniform in [-1000, 1000) and start with NaN, +inf, -inf and -0, which must survive too.
cv::Mat RandomImage(int rows, int cols, int type, uint64_t seed) {
  cv::Mat image(rows, cols, type);
  cv::RNG rng(seed);
  if (CV_MAT_DEPTH(type) == CV_32F) {
    rng.fill(image, cv::RNG::UNIFORM, -1000.0, 1000.0);
    float* p = image.ptr<float>(0);
    p[0] = std::numeric_limits<float>::quiet_NaN();
    p[1] = std::numeric_limits<float>::infinity();
    p[2] = -std::numeric_limits<float>::infinity();
    p[3] = -0.0f;
  } else {
    rng.fill(image, cv::RNG::UNIFORM, 0.0, FullScale(image) + 1.0);
  }
  return image;
}

// A smooth 8-bit image (gradients plus a slow wave) that JPEG compresses with small error.
cv::Mat SmoothImage(int rows, int cols, int type) {
  cv::Mat image(rows, cols, type);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      for (int k = 0; k < image.channels(); ++k) {
        const double v = 128 + 60 * std::sin(0.05 * c + 0.9 * k) + 50 * std::cos(0.04 * r);
        image.ptr<uint8_t>(r)[c * image.channels() + k] = cv::saturate_cast<uint8_t>(v);
      }
    }
  }
  return image;
}

// Same size, type and bytes (so NaNs compare equal to themselves).
::testing::AssertionResult BitExact(const cv::Mat& expected, const cv::Mat& actual) {
  if (expected.size() != actual.size() || expected.type() != actual.type()) {
    return ::testing::AssertionFailure()
           << "expected " << expected.cols << "x" << expected.rows << " "
           << cv::typeToString(expected.type()) << ", got " << actual.cols << "x" << actual.rows
           << " " << cv::typeToString(actual.type());
  }
  const size_t row_bytes = expected.cols * expected.elemSize();
  for (int r = 0; r < expected.rows; ++r) {
    if (std::memcmp(expected.ptr(r), actual.ptr(r), row_bytes) != 0) {
      return ::testing::AssertionFailure() << "first difference in row " << r;
    }
  }
  return ::testing::AssertionSuccess();
}

// Passes when `read` throws std::runtime_error whose message starts with `path` and contains
// `reason`.
template <typename F>
::testing::AssertionResult FailsWith(F read, const std::string& path, const std::string& reason) {
  try {
    read();
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    if (message.rfind(path, 0) != 0) {
      return ::testing::AssertionFailure() << "message does not start with the path: " << message;
    }
    if (message.find(reason) == std::string::npos) {
      return ::testing::AssertionFailure() << "message lacks '" << reason << "': " << message;
    }
    return ::testing::AssertionSuccess() << message;
  }
  return ::testing::AssertionFailure() << "no std::runtime_error thrown";
}

struct TiffCloser {
  void operator()(TIFF* tif) const { TIFFClose(tif); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffCloser>;

// What the test's own libtiff writer puts in a file.
struct TiffSpec {
  int width = 50;
  int height = 37;
  int samples = 1;                 // samples per pixel
  int bits = 8;                    // bits per sample
  int format = SAMPLEFORMAT_UINT;  //
  int photometric = PHOTOMETRIC_MINISBLACK;
  int planar = PLANARCONFIG_CONTIG;
  int compression = COMPRESSION_NONE;
  int tile_size = 0;  // square tiles of this size (a multiple of 16), or 0 for strips
  int rows_per_strip = 5;
  bool big_endian = false;
  std::vector<uint16_t> extra_samples;  // e.g. EXTRASAMPLE_UNASSALPHA for RGBA
};

// Writes a TIFF with libtiff, independently of the code under test. `samples` holds the pixels
// in file order (RGB..., interleaved, host byte order), width * height * samples values of
// bits / 8 bytes; when empty the pixels are zero (for depths that are not whole bytes).
void WriteTiffWithLibtiff(const std::string& path,
                          const TiffSpec& spec,
                          const std::vector<uint8_t>& samples = {}) {
  TiffPtr tif(TIFFOpen(path.c_str(), spec.big_endian ? "wb" : "wl"));
  ASSERT_TRUE(tif);
  TIFF* t = tif.get();
  TIFFSetField(t, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(spec.width));
  TIFFSetField(t, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(spec.height));
  TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, spec.bits);
  TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, spec.samples);
  TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, spec.format);
  TIFFSetField(t, TIFFTAG_PHOTOMETRIC, spec.photometric);
  TIFFSetField(t, TIFFTAG_PLANARCONFIG, spec.planar);
  TIFFSetField(t, TIFFTAG_COMPRESSION, spec.compression);
  if (!spec.extra_samples.empty()) {
    TIFFSetField(t, TIFFTAG_EXTRASAMPLES, static_cast<uint16_t>(spec.extra_samples.size()),
                 spec.extra_samples.data());
  }
  if (spec.photometric == PHOTOMETRIC_PALETTE) {
    std::vector<uint16_t> map(size_t{1} << spec.bits, 0);
    TIFFSetField(t, TIFFTAG_COLORMAP, map.data(), map.data(), map.data());
  }
  const bool tiled = spec.tile_size > 0;
  if (tiled) {
    TIFFSetField(t, TIFFTAG_TILEWIDTH, static_cast<uint32_t>(spec.tile_size));
    TIFFSetField(t, TIFFTAG_TILELENGTH, static_cast<uint32_t>(spec.tile_size));
  } else {
    TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, static_cast<uint32_t>(spec.rows_per_strip));
  }
  const bool separate = spec.planar == PLANARCONFIG_SEPARATE;
  const int planes = separate ? spec.samples : 1;
  const int unit_samples = separate ? 1 : spec.samples;  // samples per pixel in one plane
  const int bytes = spec.bits / 8;
  // Copies pixel (x, y) of `plane` into `dst`.
  const auto put = [&](int x, int y, int plane, uint8_t* dst) {
    if (samples.empty()) return;
    for (int s = 0; s < unit_samples; ++s) {
      const int sample = separate ? plane : s;
      const size_t at = ((static_cast<size_t>(y) * spec.width + x) * spec.samples + sample) * bytes;
      std::memcpy(dst + s * bytes, samples.data() + at, bytes);
    }
  };
  for (int plane = 0; plane < planes; ++plane) {
    if (tiled) {
      std::vector<uint8_t> tile(static_cast<size_t>(TIFFTileSize(t)));
      for (int y0 = 0; y0 < spec.height; y0 += spec.tile_size) {
        for (int x0 = 0; x0 < spec.width; x0 += spec.tile_size) {
          std::fill(tile.begin(), tile.end(), 0);
          for (int y = y0; y < std::min(spec.height, y0 + spec.tile_size); ++y) {
            for (int x = x0; x < std::min(spec.width, x0 + spec.tile_size); ++x) {
              put(x, y, plane,
                  tile.data() + ((y - y0) * spec.tile_size + (x - x0)) *
                                    static_cast<size_t>(unit_samples) * bytes);
            }
          }
          ASSERT_GE(TIFFWriteEncodedTile(t, TIFFComputeTile(t, x0, y0, 0, plane), tile.data(),
                                         static_cast<tmsize_t>(tile.size())),
                    0);
        }
      }
    } else {
      const tmsize_t line_bytes = TIFFScanlineSize(t);
      for (int y0 = 0; y0 < spec.height; y0 += spec.rows_per_strip) {
        const int rows = std::min(spec.rows_per_strip, spec.height - y0);
        std::vector<uint8_t> strip(static_cast<size_t>(rows * line_bytes), 0);
        for (int y = y0; y < y0 + rows; ++y) {
          for (int x = 0; x < spec.width; ++x) {
            put(x, y, plane,
                strip.data() + (y - y0) * line_bytes +
                    static_cast<size_t>(x) * unit_samples * bytes);
          }
        }
        ASSERT_GE(TIFFWriteEncodedStrip(t, TIFFComputeStrip(t, y0, plane), strip.data(),
                                        static_cast<tmsize_t>(strip.size())),
                  0);
      }
    }
  }
}

// A spec for `image` (gray, gray + alpha, BGR or BGRA), with the remaining fields at defaults.
TiffSpec SpecFor(const cv::Mat& image) {
  TiffSpec spec;
  spec.width = image.cols;
  spec.height = image.rows;
  spec.samples = image.channels();
  spec.bits = static_cast<int>(8 * image.elemSize1());
  spec.format = image.depth() == CV_32F ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT;
  spec.photometric = image.channels() >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK;
  if (image.channels() == 2 || image.channels() == 4) {
    spec.extra_samples = {EXTRASAMPLE_UNASSALPHA};
  }
  return spec;
}

// The samples of `image` (gray or BGR) in file order: gray, or RGB interleaved.
std::vector<uint8_t> FileSamples(const cv::Mat& image) {
  cv::Mat file_order;  // a new, continuous buffer: `image` is not touched
  if (image.channels() == 3) {
    cv::cvtColor(image, file_order, cv::COLOR_BGR2RGB);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, file_order, cv::COLOR_BGRA2RGBA);
  } else {
    file_order = image.clone();
  }
  return std::vector<uint8_t>(file_order.datastart, file_order.dataend);
}

// A tag of the first directory of the TIFF at `path`, read with libtiff (0 when absent).
uint32_t TiffTag(const std::string& path, ttag_t tag) {
  TiffPtr tif(TIFFOpen(path.c_str(), "r"));
  if (!tif) return 0;
  uint32_t value32 = 0;
  uint16_t value16 = 0;
  if (tag == TIFFTAG_ROWSPERSTRIP || tag == TIFFTAG_IMAGEWIDTH || tag == TIFFTAG_IMAGELENGTH) {
    return TIFFGetField(tif.get(), tag, &value32) ? value32 : 0;
  }
  return TIFFGetField(tif.get(), tag, &value16) ? value16 : 0;
}

// A minimal little-endian 8-bit gray TIFF, one uncompressed strip, directory before the pixels
// (unlike libtiff, which writes it last), so that cutting the file keeps the header readable.
std::string HandMadeGrayTiff(int width, int height, const std::vector<uint8_t>& pixels) {
  std::string out("II*\0", 4);
  const auto u16 = [&](uint32_t v) {
    out.push_back(static_cast<char>(v & 0xFF));
    out.push_back(static_cast<char>((v >> 8) & 0xFF));
  };
  const auto u32 = [&](uint32_t v) {
    u16(v & 0xFFFF);
    u16(v >> 16);
  };
  constexpr int kEntries = 9;
  const uint32_t data_offset = 8 + 2 + kEntries * 12 + 4;
  u32(8);  // offset of the first directory
  u16(kEntries);
  const auto entry = [&](uint16_t tag, uint16_t type, uint32_t value) {
    u16(tag);
    u16(type);
    u32(1);
    if (type == 3) {  // SHORT: left-justified in the 4-byte value field
      u16(value);
      u16(0);
    } else {
      u32(value);
    }
  };
  entry(256, 4, width);           // ImageWidth, LONG
  entry(257, 4, height);          // ImageLength
  entry(258, 3, 8);               // BitsPerSample
  entry(259, 3, 1);               // Compression: none
  entry(262, 3, 1);               // Photometric: min-is-black
  entry(273, 4, data_offset);     // StripOffsets
  entry(277, 3, 1);               // SamplesPerPixel
  entry(278, 4, height);          // RowsPerStrip
  entry(279, 4, width * height);  // StripByteCounts
  u32(0);                         // no next directory
  out.append(pixels.begin(), pixels.end());
  return out;
}

std::string TestDataDir() { return FRINGE_TEST_DATA_DIR; }

// ---------------------------------------------------------------------------------------------
// Round trips.

struct RoundTripCase {
  std::string extension;
  int type;
};

void PrintTo(const RoundTripCase& c, std::ostream* os) {
  *os << c.extension << " " << cv::typeToString(c.type);
}

class ImageIoRoundTrip : public ::testing::TestWithParam<RoundTripCase> {};

TEST_P(ImageIoRoundTrip, IsBitExact) {
  TempDir dir;
  const std::string path = dir.File("image" + GetParam().extension);
  // Odd sizes so that no row length is a multiple of anything convenient. Seed 7.
  const cv::Mat image = RandomImage(37, 53, GetParam().type, 7);
  WriteImage(path, image);
  EXPECT_TRUE(BitExact(image, ReadImage(path)));
  EXPECT_EQ(Entries(dir.path()).size(), 1u);  // no temporary left behind
}

INSTANTIATE_TEST_SUITE_P(Formats,
                         ImageIoRoundTrip,
                         ::testing::Values(RoundTripCase{".tiff", CV_8UC1},
                                           RoundTripCase{".tiff", CV_16UC1},
                                           RoundTripCase{".tiff", CV_8UC3},
                                           RoundTripCase{".tiff", CV_16UC3},
                                           RoundTripCase{".tiff", CV_32FC1},
                                           RoundTripCase{".tif", CV_16UC1},
                                           RoundTripCase{".TIF", CV_8UC3},
                                           RoundTripCase{".png", CV_8UC1},
                                           RoundTripCase{".png", CV_16UC1},
                                           RoundTripCase{".png", CV_8UC3},
                                           RoundTripCase{".png", CV_16UC3},
                                           RoundTripCase{".PNG", CV_16UC3},
                                           RoundTripCase{".bmp", CV_8UC1},
                                           RoundTripCase{".bmp", CV_8UC3}),
                         [](const ::testing::TestParamInfo<RoundTripCase>& info) {
                           std::string name = info.param.extension.substr(1) + "_" +
                                              cv::typeToString(info.param.type);
                           for (char& c : name) {
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           }
                           return name + "_" + std::to_string(info.index);
                         });

TEST(ImageIo, TiffIsUncompressedWithSeveralStrips) {
  TempDir dir;
  const std::string path = dir.File("big.tiff");
  const cv::Mat image = RandomImage(400, 600, CV_16UC3, 11);  // 1.44 MB of pixels, seed 11
  WriteImage(path, image);
  EXPECT_EQ(TiffTag(path, TIFFTAG_COMPRESSION), static_cast<uint32_t>(COMPRESSION_NONE));
  EXPECT_EQ(TiffTag(path, TIFFTAG_BITSPERSAMPLE), 16u);
  EXPECT_EQ(TiffTag(path, TIFFTAG_SAMPLESPERPIXEL), 3u);
  const uint32_t rows_per_strip = TiffTag(path, TIFFTAG_ROWSPERSTRIP);
  EXPECT_GT(rows_per_strip, 1u);
  EXPECT_LT(rows_per_strip, 400u);
  EXPECT_TRUE(BitExact(image, ReadImage(path)));
}

TEST(ImageIo, FloatTiffIsIeeeFloat) {
  TempDir dir;
  const std::string path = dir.File("map.tiff");
  WriteImage(path, RandomImage(8, 9, CV_32FC1, 3));
  EXPECT_EQ(TiffTag(path, TIFFTAG_SAMPLEFORMAT), static_cast<uint32_t>(SAMPLEFORMAT_IEEEFP));
  EXPECT_EQ(TiffTag(path, TIFFTAG_BITSPERSAMPLE), 32u);
}

TEST(ImageIo, WritesNonContinuousRegion) {
  TempDir dir;
  const cv::Mat parent = RandomImage(40, 60, CV_16UC3, 5);
  const cv::Mat region = parent(cv::Rect(7, 3, 31, 22));
  ASSERT_FALSE(region.isContinuous());
  for (const std::string name : {"roi.tiff", "roi.png"}) {
    WriteImage(dir.File(name), region);
    EXPECT_TRUE(BitExact(region, ReadImage(dir.File(name)))) << name;
  }
}

TEST(ImageIo, JpegRoundTripIsClose) {
  // Quality 95 on a smooth image: measured mean error ~0.5, max ~4 grey levels; the bounds
  // leave room for libjpeg versions while catching a channel swap or a wrong depth.
  constexpr double kMeanTol = 1.5;
  constexpr double kMaxTol = 12;
  TempDir dir;
  for (const int type : {CV_8UC1, CV_8UC3}) {
    for (const std::string name : {"a.jpg", "b.JPEG"}) {
      const std::string path = dir.File(name);
      const cv::Mat image = SmoothImage(64, 80, type);
      WriteImage(path, image);
      const cv::Mat back = ReadImage(path);
      ASSERT_EQ(back.type(), type);
      ASSERT_EQ(back.size(), image.size());
      cv::Mat diff;
      cv::absdiff(image, back, diff);
      double max_diff = 0;
      cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
      EXPECT_LT(cv::mean(diff.reshape(1))[0], kMeanTol) << name;
      EXPECT_LE(max_diff, kMaxTol) << name;
    }
  }
}

TEST(ImageIo, ColourFilesAreRgbAndMemoryIsBgr) {
  TempDir dir;
  cv::Mat image(4, 5, CV_8UC3, cv::Scalar(0, 0, 0));
  image.at<cv::Vec3b>(1, 2) = cv::Vec3b(0, 0, 255);  // pure red, in BGR order
  for (const std::string name : {"red.tiff", "red.png", "red.bmp"}) {
    const std::string path = dir.File(name);
    WriteImage(path, image);
    EXPECT_EQ(ReadImage(path + ":red").at<uint8_t>(1, 2), 255) << name;
    EXPECT_EQ(ReadImage(path + ":green").at<uint8_t>(1, 2), 0) << name;
    EXPECT_EQ(ReadImage(path + ":blue").at<uint8_t>(1, 2), 0) << name;
    // OpenCV's own reader (BGR in memory too) agrees, so the file itself is in RGB order.
    EXPECT_TRUE(BitExact(image, cv::imread(path, cv::IMREAD_UNCHANGED))) << name;
  }
  // And libtiff sees R first.
  TiffPtr tif(TIFFOpen(dir.File("red.tiff").c_str(), "r"));
  ASSERT_TRUE(tif);
  std::vector<uint8_t> line(static_cast<size_t>(TIFFScanlineSize(tif.get())));
  ASSERT_EQ(TIFFReadScanline(tif.get(), line.data(), 1, 0), 1);
  EXPECT_EQ(line[2 * 3 + 0], 255);
  EXPECT_EQ(line[2 * 3 + 2], 0);
}

// ---------------------------------------------------------------------------------------------
// TIFFs from other writers.

TEST(ImageIo, ReadsOpenCvLzwTiffs) {
  TempDir dir;
  for (const int type : {CV_8UC1, CV_16UC1, CV_8UC3, CV_16UC3, CV_32FC1}) {
    const std::string path = dir.File("opencv_" + std::to_string(type) + ".tiff");
    const cv::Mat image = RandomImage(45, 67, type, 13);  // seed 13
    ASSERT_TRUE(cv::imwrite(path, image, {cv::IMWRITE_TIFF_COMPRESSION, COMPRESSION_LZW}));
    if (CV_MAT_DEPTH(type) != CV_32F) {  // OpenCV 4.6 writes float uncompressed
      ASSERT_EQ(TiffTag(path, TIFFTAG_COMPRESSION), static_cast<uint32_t>(COMPRESSION_LZW));
    }
    EXPECT_TRUE(BitExact(image, ReadImage(path))) << cv::typeToString(type);
  }
}

TEST(ImageIo, ReadsTiledTiffs) {
  TempDir dir;
  struct Case {
    int type;
    int compression;
  };
  for (const Case c : {Case{CV_8UC3, COMPRESSION_NONE}, Case{CV_16UC1, COMPRESSION_NONE},
                       Case{CV_16UC3, COMPRESSION_LZW}, Case{CV_32FC1, COMPRESSION_DEFLATE}}) {
    const std::string path = dir.File("tiled_" + std::to_string(c.type) + ".tif");
    const cv::Mat image = RandomImage(37, 50, c.type, 17);  // 4 x 3 tiles, cut at two edges
    TiffSpec spec = SpecFor(image);
    spec.compression = c.compression;
    spec.tile_size = 16;
    WriteTiffWithLibtiff(path, spec, FileSamples(image));
    ASSERT_TRUE(TIFFIsTiled(TiffPtr(TIFFOpen(path.c_str(), "r")).get()));
    EXPECT_TRUE(BitExact(image, ReadImage(path))) << cv::typeToString(c.type);
  }
}

TEST(ImageIo, ReadsSeparatePlanes) {
  TempDir dir;
  for (const int tile_size : {0, 16}) {
    for (const int type : {CV_8UC3, CV_16UC3}) {
      const std::string path = dir.File("planar.tiff");
      const cv::Mat image = RandomImage(37, 50, type, 19);
      TiffSpec spec = SpecFor(image);
      spec.planar = PLANARCONFIG_SEPARATE;
      spec.tile_size = tile_size;
      WriteTiffWithLibtiff(path, spec, FileSamples(image));
      EXPECT_TRUE(BitExact(image, ReadImage(path))) << "tile " << tile_size;
    }
  }
}

TEST(ImageIo, ReadsBigEndianTiffs) {
  TempDir dir;
  for (const int type : {CV_16UC1, CV_16UC3, CV_32FC1}) {
    const std::string path = dir.File("motorola.tiff");
    const cv::Mat image = RandomImage(20, 30, type, 23);
    TiffSpec spec = SpecFor(image);
    spec.big_endian = true;
    WriteTiffWithLibtiff(path, spec, FileSamples(image));
    ASSERT_EQ(Slurp(path).substr(0, 2), "MM");
    EXPECT_TRUE(BitExact(image, ReadImage(path))) << cv::typeToString(type);
  }
}

TEST(ImageIo, InvertsMinIsWhite) {
  TempDir dir;
  for (const int type : {CV_8UC1, CV_16UC1}) {
    for (const int tile_size : {0, 16}) {
      const std::string path = dir.File("white.tiff");
      const cv::Mat stored = RandomImage(21, 34, type, 29);
      TiffSpec spec = SpecFor(stored);
      spec.photometric = PHOTOMETRIC_MINISWHITE;
      spec.tile_size = tile_size;
      WriteTiffWithLibtiff(path, spec, FileSamples(stored));
      cv::Mat expected;
      cv::subtract(cv::Scalar::all(FullScale(stored)), stored, expected);  // 0 = white
      EXPECT_TRUE(BitExact(expected, ReadImage(path))) << cv::typeToString(type);
    }
  }
}

TEST(ImageIo, DropsAlpha) {
  TempDir dir;
  for (const int depth : {CV_8U, CV_16U}) {
    for (const int tile_size : {0, 16}) {
      // RGBA.
      const cv::Mat bgra = RandomImage(21, 34, CV_MAKETYPE(depth, 4), 31);
      cv::Mat bgr;
      cv::cvtColor(bgra, bgr, cv::COLOR_BGRA2BGR);
      TiffSpec spec = SpecFor(bgra);
      spec.tile_size = tile_size;
      WriteTiffWithLibtiff(dir.File("rgba.tiff"), spec, FileSamples(bgra));
      EXPECT_TRUE(BitExact(bgr, ReadImage(dir.File("rgba.tiff"))));
      // Gray + alpha.
      const cv::Mat gray_alpha = RandomImage(21, 34, CV_MAKETYPE(depth, 2), 37);
      cv::Mat gray;
      cv::extractChannel(gray_alpha, gray, 0);
      spec = SpecFor(gray_alpha);
      spec.tile_size = tile_size;
      WriteTiffWithLibtiff(dir.File("ga.tiff"), spec, FileSamples(gray_alpha));
      EXPECT_TRUE(BitExact(gray, ReadImage(dir.File("ga.tiff"))));
    }
  }
  // A BGRA PNG through OpenCV.
  const cv::Mat bgra = RandomImage(10, 12, CV_8UC4, 41);
  cv::Mat bgr;
  cv::cvtColor(bgra, bgr, cv::COLOR_BGRA2BGR);
  ASSERT_TRUE(cv::imwrite(dir.File("rgba.png"), bgra));
  EXPECT_TRUE(BitExact(bgr, ReadImage(dir.File("rgba.png"))));
}

TEST(ImageIo, ReadsTiffWithHeaderFirst) {
  TempDir dir;
  std::vector<uint8_t> pixels(12 * 7);
  for (size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<uint8_t>(3 * i);
  Spit(dir.File("hand.tiff"), HandMadeGrayTiff(12, 7, pixels));
  const cv::Mat expected = cv::Mat(7, 12, CV_8UC1, pixels.data()).clone();
  EXPECT_TRUE(BitExact(expected, ReadImage(dir.File("hand.tiff"))));
}

// ---------------------------------------------------------------------------------------------
// Channels and references.

TEST(ImageIo, ChannelsOfColourImage) {
  TempDir dir;
  for (const int type : {CV_8UC3, CV_16UC3}) {
    const std::string path = dir.File("colour.tiff");
    const cv::Mat image = RandomImage(15, 16, type, 43);
    WriteImage(path, image);
    for (int index = 0; index < 3; ++index) {
      cv::Mat expected;
      cv::extractChannel(image, expected, index);
      const std::string name = index == 0 ? "blue" : index == 1 ? "green" : "red";
      EXPECT_TRUE(BitExact(expected, ReadImage(path + ":" + name))) << name;
    }
    cv::Mat luminance;
    cv::cvtColor(image, luminance, cv::COLOR_BGR2GRAY);
    EXPECT_TRUE(BitExact(luminance, ReadImage(path + ":gray")));
  }
}

TEST(ImageIo, GrayChannelOfGrayImageIsTheImage) {
  TempDir dir;
  const std::string path = dir.File("gray.png");
  const cv::Mat image = RandomImage(15, 16, CV_16UC1, 47);
  WriteImage(path, image);
  EXPECT_TRUE(BitExact(image, ReadImage(path + ":gray")));
}

TEST(ImageIo, ColourChannelOfGrayImageIsAnError) {
  TempDir dir;
  const std::string path = dir.File("gray.tiff");
  WriteImage(path, RandomImage(5, 6, CV_8UC1, 53));
  for (const std::string channel : {"red", "green", "blue"}) {
    EXPECT_TRUE(FailsWith([&] { ReadImage(path + ":" + channel); }, path, "grayscale"));
    EXPECT_TRUE(FailsWith([&] { ReadImage(path + ":" + channel); }, path, channel));
  }
}

TEST(ImageIo, UnknownChannelListsKnownNames) {
  TempDir dir;
  const std::string path = dir.File("colour.png");
  WriteImage(path, RandomImage(5, 6, CV_8UC3, 59));
  EXPECT_TRUE(FailsWith([&] { ReadImage(path + ":rouge"); }, path, "'rouge'"));
  EXPECT_TRUE(FailsWith([&] { ReadImage(path + ":rouge"); }, path, "red, green, blue, gray"));
  EXPECT_TRUE(FailsWith([&] { ReadImage(path + ":Red"); }, path, "red, green, blue, gray"));
}

TEST(ImageIo, LiteralFileNameWithColonWins) {
  TempDir dir;
  const cv::Mat colour = RandomImage(6, 7, CV_8UC3, 61);
  const cv::Mat other = RandomImage(6, 7, CV_8UC3, 67);
  WriteImage(dir.File("pic.png"), other);
  WriteImage(dir.File("colour.png"), colour);
  fs::rename(dir.File("colour.png"), dir.File("pic.png:red"));  // literally named "pic.png:red"
  EXPECT_TRUE(BitExact(colour, ReadImage(dir.File("pic.png:red"))));
  cv::Mat green;
  cv::extractChannel(colour, green, 1);
  EXPECT_TRUE(BitExact(green, ReadImage(dir.File("pic.png:red:green"))));
  // A colon whose suffix is no channel name is fine when the file exists.
  WriteImage(dir.File("frame:01.png"), colour);
  EXPECT_TRUE(BitExact(colour, ReadImage(dir.File("frame:01.png"))));
  // A colon in a folder name is not taken for a channel.
  fs::create_directories(fs::path(dir.path()) / "t12:30");
  WriteImage(dir.File("t12:30/x.tiff"), colour);
  EXPECT_TRUE(BitExact(colour, ReadImage(dir.File("t12:30/x.tiff"))));
  const std::string missing = dir.File("t13:30/x.tiff");
  EXPECT_TRUE(FailsWith([&] { ReadImage(missing); }, missing, "does not exist"));
}

TEST(ImageReference, ParsesOnlyKnownChannelSuffixes) {
  // None of these files exist, so only the text decides.
  const std::string base = "/nonexistent/fringe/frame.jpg";
  EXPECT_EQ(ParseImageReference(base).path, base);
  EXPECT_EQ(ParseImageReference(base).channel, Channel::kAll);
  const struct {
    std::string suffix;
    Channel channel;
  } cases[] = {{"red", Channel::kRed},
               {"green", Channel::kGreen},
               {"blue", Channel::kBlue},
               {"gray", Channel::kGray}};
  for (const auto& c : cases) {
    const ImageReference parsed = ParseImageReference(base + ":" + c.suffix);
    EXPECT_EQ(parsed.path, base);
    EXPECT_EQ(parsed.channel, c.channel);
  }
  const ImageReference two = ParseImageReference("/nonexistent/a:b.png:blue");
  EXPECT_EQ(two.path, "/nonexistent/a:b.png");
  EXPECT_EQ(two.channel, Channel::kBlue);
  const ImageReference folder = ParseImageReference("/nonexistent/run:3/frame.png");
  EXPECT_EQ(folder.path, "/nonexistent/run:3/frame.png");
  EXPECT_EQ(folder.channel, Channel::kAll);
  EXPECT_THROW(ParseImageReference(base + ":all"), std::runtime_error);
  EXPECT_THROW(ParseImageReference(base + ":"), std::runtime_error);
  EXPECT_THROW(ParseImageReference(base + ":grey"), std::runtime_error);
}

TEST(ImageReference, ChannelNamesRoundTrip) {
  for (const Channel channel :
       {Channel::kAll, Channel::kRed, Channel::kGreen, Channel::kBlue, Channel::kGray}) {
    EXPECT_EQ(ChannelFromString(ToString(channel)), channel);
  }
  EXPECT_EQ(ToString(Channel::kGray), "gray");
  try {
    ChannelFromString("purple");
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'purple'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("red, green, blue, gray"), std::string::npos);
  }
}

// ---------------------------------------------------------------------------------------------
// Scaling.

TEST(ImageIo, FullScaleAndUnitFloat) {
  EXPECT_EQ(FullScale(cv::Mat(1, 1, CV_8UC3)), 255.0);
  EXPECT_EQ(FullScale(cv::Mat(1, 1, CV_16UC1)), 65535.0);
  EXPECT_EQ(FullScale(cv::Mat(1, 1, CV_32FC1)), 1.0);
  EXPECT_THROW(FullScale(cv::Mat(1, 1, CV_64FC1)), std::runtime_error);

  const cv::Mat u16 = (cv::Mat_<uint16_t>(1, 3) << 0, 32768, 65535);
  const cv::Mat unit = ToUnitFloat(u16);
  ASSERT_EQ(unit.type(), CV_32FC1);
  EXPECT_EQ(unit.at<float>(0), 0.0f);
  EXPECT_FLOAT_EQ(unit.at<float>(1), 32768.0f / 65535.0f);
  EXPECT_EQ(unit.at<float>(2), 1.0f);
  const cv::Mat u8(2, 2, CV_8UC3, cv::Scalar(255, 0, 51));
  const cv::Mat unit3 = ToUnitFloat(u8);
  ASSERT_EQ(unit3.type(), CV_32FC3);
  EXPECT_EQ(unit3.at<cv::Vec3f>(1, 1)[0], 1.0f);
  EXPECT_FLOAT_EQ(unit3.at<cv::Vec3f>(1, 1)[2], 0.2f);
  const cv::Mat f = (cv::Mat_<float>(1, 2) << -0.5f, 2.0f);
  EXPECT_TRUE(BitExact(f, ToUnitFloat(f)));
  EXPECT_THROW(ToUnitFloat(cv::Mat()), std::runtime_error);
}

// ---------------------------------------------------------------------------------------------
// Batch reads.

TEST(ImageIo, ReadImageIntoReusesBuffer) {
  TempDir dir;
  for (const std::string name : {"a.tiff", "a.png"}) {
    const std::string first = dir.File("first_" + name);
    const std::string second = dir.File("second_" + name);
    const cv::Mat image1 = RandomImage(30, 40, CV_16UC3, 71);
    const cv::Mat image2 = RandomImage(30, 40, CV_16UC3, 73);
    WriteImage(first, image1);
    WriteImage(second, image2);
    cv::Mat buffer;
    ReadImageInto(first, &buffer);
    const uchar* data = buffer.data;
    EXPECT_TRUE(BitExact(image1, buffer));
    ReadImageInto(second, &buffer);
    EXPECT_EQ(buffer.data, data) << name;
    EXPECT_TRUE(BitExact(image2, buffer));
    // A channel reference reuses the 1-channel buffer too.
    cv::Mat red;
    ReadImageInto(first + ":red", &red);
    const uchar* red_data = red.data;
    ReadImageInto(second + ":red", &red);
    EXPECT_EQ(red.data, red_data) << name;
    cv::Mat expected;
    cv::extractChannel(image2, expected, 2);
    EXPECT_TRUE(BitExact(expected, red));
    // A different size or type reallocates.
    WriteImage(dir.File("small_" + name), RandomImage(3, 4, CV_8UC1, 79));
    ReadImageInto(dir.File("small_" + name), &buffer);
    EXPECT_EQ(buffer.size(), cv::Size(4, 3));
    EXPECT_EQ(buffer.type(), CV_8UC1);
  }
}

TEST(ImageIo, ReadImageIntoFillsRegionOfLargerImage) {
  TempDir dir;
  const cv::Mat image = RandomImage(30, 40, CV_8UC3, 83);
  WriteImage(dir.File("a.tiff"), image);
  cv::Mat canvas(50, 70, CV_8UC3, cv::Scalar::all(9));
  cv::Mat region = canvas(cv::Rect(20, 10, 40, 30));
  ReadImageInto(dir.File("a.tiff"), &region);
  EXPECT_EQ(region.data, canvas.ptr(10) + 20 * 3);  // cv::Mat::create kept the view
  EXPECT_TRUE(BitExact(image, canvas(cv::Rect(20, 10, 40, 30))));
  EXPECT_EQ(canvas.at<cv::Vec3b>(0, 0), cv::Vec3b(9, 9, 9));
}

// ---------------------------------------------------------------------------------------------
// Real data.

TEST(ImageIoRealData, PegsPhotoelasticJpeg) {
  // A real photoelastic frame from PeGS: Daniels, Kollmer & Puckett, Rev. Sci. Instrum. 88,
  // 051808 (2017). Red channel: particles; green: fringes.
  const std::string path = TestDataDir() + "/pegs/pegs_step09-0001.jpg";
  ASSERT_TRUE(fs::exists(path)) << path << " missing: the real test images ship in tests/data";
  const cv::Mat image = ReadImage(path);
  EXPECT_EQ(image.cols, 900);
  EXPECT_EQ(image.rows, 800);
  EXPECT_EQ(image.type(), CV_8UC3);
  for (const std::string channel : {"red", "green"}) {
    const cv::Mat plane = ReadImage(path + ":" + channel);
    EXPECT_EQ(plane.type(), CV_8UC1) << channel;
    EXPECT_EQ(plane.size(), image.size()) << channel;
  }
  cv::Mat red;
  cv::extractChannel(image, red, 2);
  EXPECT_TRUE(BitExact(red, ReadImage(path + ":red")));
}

TEST(ImageIoRealData, PepeBmp) {
  // From the pepe project (J. Featherstone), MIT licence.
  const std::string path = TestDataDir() + "/pepe/test_circles_1.bmp";
  ASSERT_TRUE(fs::exists(path)) << path << " missing: the real test images ship in tests/data";
  const cv::Mat image = ReadImage(path);
  EXPECT_EQ(image.cols, 500);
  EXPECT_EQ(image.rows, 500);
  EXPECT_EQ(image.depth(), CV_8U);
}

// ---------------------------------------------------------------------------------------------
// Read errors.

TEST(ImageIoErrors, MissingFile) {
  TempDir dir;
  const std::string path = dir.File("missing.tiff");
  EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "does not exist"));
  EXPECT_TRUE(FailsWith([&] { ReadImage(path + ":red"); }, path, "does not exist"));
}

TEST(ImageIoErrors, Folder) {
  TempDir dir;
  const std::string path = dir.File("folder.png");
  fs::create_directories(path);
  EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "folder"));
}

TEST(ImageIoErrors, EmptyFile) {
  TempDir dir;
  for (const std::string name : {"empty.tiff", "empty.png", "empty.jpg"}) {
    const std::string path = dir.File(name);
    Spit(path, "");
    EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "empty"));
  }
}

TEST(ImageIoErrors, TruncatedTiff) {
  TempDir dir;
  // Ours (directory last): the cut removes the directory.
  const std::string ours = dir.File("ours.tiff");
  WriteImage(ours, RandomImage(64, 64, CV_16UC1, 89));
  Truncate(ours, 0.5);
  EXPECT_TRUE(FailsWith([&] { ReadImage(ours); }, ours, "truncated or corrupt TIFF"));
  // OpenCV's LZW.
  const std::string lzw = dir.File("lzw.tiff");
  ASSERT_TRUE(cv::imwrite(lzw, RandomImage(64, 64, CV_8UC3, 97)));
  Truncate(lzw, 0.5);
  EXPECT_TRUE(FailsWith([&] { ReadImage(lzw); }, lzw, "truncated or corrupt TIFF"));
  // Directory first: the header survives, the pixels do not.
  const std::string hand = dir.File("hand.tiff");
  Spit(hand, HandMadeGrayTiff(40, 30, std::vector<uint8_t>(40 * 30, 128)));
  Truncate(hand, 0.5);
  EXPECT_TRUE(FailsWith([&] { ReadImage(hand); }, hand, "truncated or corrupt TIFF"));
  // Only the header.
  const std::string header = dir.File("header.tiff");
  Spit(header, std::string("II*\0", 4));
  EXPECT_TRUE(FailsWith([&] { ReadImage(header); }, header, "truncated or corrupt TIFF"));
}

TEST(ImageIoErrors, TruncatedPngJpegBmp) {
  TempDir dir;
  for (const std::string name : {"cut.png", "cut.jpg", "cut.bmp"}) {
    const std::string path = dir.File(name);
    WriteImage(
        path, name == "cut.jpg" ? SmoothImage(64, 64, CV_8UC3) : RandomImage(64, 64, CV_8UC3, 101));
    Truncate(path, 0.5);
    EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "truncated")) << name;
  }
}

TEST(ImageIoErrors, JpegWithTrailingDataStillReads) {
  // Some cameras append data after the end-of-image marker; that is not truncation.
  TempDir dir;
  const std::string path = dir.File("trailer.jpg");
  const cv::Mat image = SmoothImage(32, 32, CV_8UC3);
  WriteImage(path, image);
  Spit(path, Slurp(path) + std::string(100, '\x01'));
  EXPECT_EQ(ReadImage(path).size(), image.size());
}

TEST(ImageIoErrors, CorruptBytes) {
  TempDir dir;
  cv::RNG rng(103);  // seed 103
  std::string noise(4096, '\0');
  for (char& c : noise) c = static_cast<char>(rng.uniform(0, 256));
  for (const std::string name : {"noise.png", "noise.jpg", "noise.bmp", "noise.raw"}) {
    const std::string path = dir.File(name);
    Spit(path, noise);
    EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "not an image OpenCV can decode"));
  }
  const std::string tiff = dir.File("noise.tiff");
  Spit(tiff, noise);
  EXPECT_TRUE(FailsWith([&] { ReadImage(tiff); }, tiff, "truncated or corrupt TIFF"));
  // A TIFF header followed by noise.
  const std::string garbage = dir.File("garbage.tif");
  Spit(garbage, std::string("II*\0", 4) + noise);
  EXPECT_TRUE(FailsWith([&] { ReadImage(garbage); }, garbage, "TIFF"));
}

TEST(ImageIoErrors, UnsupportedTiffs) {
  TempDir dir;
  struct Case {
    std::string name;
    TiffSpec spec;
    std::string reason;
  };
  std::vector<Case> cases;
  TiffSpec one_bit;
  one_bit.bits = 1;
  one_bit.photometric = PHOTOMETRIC_MINISWHITE;
  cases.push_back({"bilevel", one_bit, "1 bits per sample (supported: 8, 16, 32-bit float)"});
  TiffSpec twelve_bit;
  twelve_bit.bits = 12;
  cases.push_back({"12bit", twelve_bit, "12 bits per sample (supported: 8, 16, 32-bit float)"});
  TiffSpec signed_int;
  signed_int.bits = 16;
  signed_int.format = SAMPLEFORMAT_INT;
  cases.push_back({"signed", signed_int, "signed integer"});
  TiffSpec uint32;
  uint32.bits = 32;
  cases.push_back({"uint32", uint32, "32-bit integer"});
  TiffSpec double_float;
  double_float.bits = 64;
  double_float.format = SAMPLEFORMAT_IEEEFP;
  cases.push_back({"double", double_float, "64 bits per sample"});
  TiffSpec float_rgb;
  float_rgb.bits = 32;
  float_rgb.samples = 3;
  float_rgb.format = SAMPLEFORMAT_IEEEFP;
  float_rgb.photometric = PHOTOMETRIC_RGB;
  cases.push_back({"float_rgb", float_rgb, "32-bit float colour"});
  TiffSpec palette;
  palette.photometric = PHOTOMETRIC_PALETTE;
  cases.push_back({"palette", palette, "photometric interpretation palette"});
  TiffSpec cmyk;
  cmyk.samples = 4;
  cmyk.photometric = PHOTOMETRIC_SEPARATED;
  cases.push_back({"cmyk", cmyk, "photometric interpretation separated (CMYK)"});
  for (const Case& c : cases) {
    const std::string path = dir.File(c.name + ".tiff");
    WriteTiffWithLibtiff(path, c.spec);
    EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "unsupported TIFF: " + c.reason))
        << c.name;
  }
}

// A 20 x 18 8-bit gray PackBits TIFF in 190 bytes whose tiles are `tile_width` x 16 pixels (the
// input fuzz_tiff found with 134217744: fuzz/regressions.md).
std::string TiledGrayTiff(uint32_t tile_width) {
  std::string bytes = std::string(
      "\x49\x49\x2a\x00\x08\x00\x00\x00\x0c\x00\x00\x01\x04\x00\x01\x00"
      "\x00\x00\x14\x00\x00\x00\x01\x01\x04\x00\x01\x00\x00\x00\x12\x00"
      "\x00\x00\x02\x01\x03\x00\x01\x00\x00\x00\x08\x00\x00\x00\x03\x01"
      "\x03\x00\x01\x00\x00\x00\x05\x80\x00\x00\x06\x01\x03\x00\x01\x00"
      "\x00\x00\x01\x00\x00\x00\x15\x01\x03\x00\x01\x00\x00\x00\x01\x00"
      "\x00\x00\x1c\x01\x03\x00\x01\x00\x00\x00\x01\x00\x00\x00\x42\x01"
      "\x04\x00\x01\x00\x00\x00\x10\x00\x00\x08\x43\x01\x04\x00\x01\x00"
      "\x00\x00\x10\x00\x00\x00\x44\x01\x04\x00\x04\x00\x00\x00\x9e\x00"
      "\x00\x00\x45\x01\x04\x00\x04\x00\x00\x00\xae\x00\x00\x00\x53\x01"
      "\x03\x00\x01\x00\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00\xbe\x00"
      "\x00\x00\xbe\x01\x00\x00\xbe\x02\x00\x00\xbe\x03\x00\x00\x00\x01"
      "\x00\x00\x00\x01\x00\x00\x00\x01\x00\x00\x00\x01\x00\x00",
      190);
  const size_t at = 0x66;  // the TileWidth entry's value, little-endian
  for (int i = 0; i < 4; ++i) bytes[at + i] = static_cast<char>(tile_width >> (8 * i));
  return bytes;
}

// fuzz_tiff found it (fuzz/regressions.md): a 20 x 18 PackBits TIFF whose tiles are 134217744 x
// 16 pixels. The tile buffer (2 GiB) was allocated before a byte was decoded; now the tile, like
// the image, is refused by the reader's cap before anything is allocated.
TEST(ImageIoErrors, HugeTilesAreRefusedBeforeAllocating) {
  TempDir dir;
  const std::string path = dir.File("huge_tiles.tif");
  Spit(path, TiledGrayTiff(134217744));
  EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path,
                        "unsupported TIFF: tiles of 134217744 x 16 pixels (2147483904 bytes) are "
                        "above the reader's cap of 536870912 bytes"));
}

// ---------------------------------------------------------------------------------------------
// The pixel cap: checked from the header, before any pixel is allocated.

// Sets FRINGE_MAX_PIXELS (or unsets it, for nullptr) for its lifetime, then restores it.
class ScopedMaxPixels {
 public:
  explicit ScopedMaxPixels(const char* value) {
    if (const char* old = std::getenv(kMaxPixelsVariable)) old_ = old;
    if (value != nullptr) {
      setenv(kMaxPixelsVariable, value, 1);
    } else {
      unsetenv(kMaxPixelsVariable);
    }
  }
  ~ScopedMaxPixels() {
    if (old_) {
      setenv(kMaxPixelsVariable, old_->c_str(), 1);
    } else {
      unsetenv(kMaxPixelsVariable);
    }
  }

 private:
  std::optional<std::string> old_;
};

// A lower pixel cap lowers the tile cap too: no tile may hold more bytes than the largest image
// the cap admits (8 bytes a pixel), so FRINGE_MAX_PIXELS bounds all the TIFF reader allocates.
TEST(ImageIoPixelCap, TilesAreBoundedByTheLargestImageTheCapAdmits) {
  TempDir dir;
  const std::string path = dir.File("tiles.tif");
  Spit(path, TiledGrayTiff(65536));  // tiles of 65536 x 16 = 1 MiB
  {
    ScopedMaxPixels cap("65536");  // images of at most 65536 px: 512 KiB of samples
    EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path,
                          "unsupported TIFF: tiles of 65536 x 16 pixels (1048576 bytes) are above "
                          "the reader's cap of 524288 bytes"));
  }
  // The default cap admits the tile: the reader goes on to decode it, and the tile's bytes are
  // not a tile of that size.
  ScopedMaxPixels unset(nullptr);
  EXPECT_TRUE(
      FailsWith([&] { ReadImage(path); }, path, "truncated or corrupt TIFF: cannot read tile 0"));
}

void SetBigEndian(std::string* bytes, size_t at, uint32_t value, int n) {
  for (int i = 0; i < n; ++i) (*bytes)[at + i] = static_cast<char>(value >> (8 * (n - 1 - i)));
}

// An encoded JPEG's start-of-frame offset (the marker's first byte).
size_t JpegFrameOffset(const std::string& jpeg) {
  for (size_t i = 2; i + 1 < jpeg.size(); ++i) {
    if (static_cast<unsigned char>(jpeg[i]) == 0xFF &&
        static_cast<unsigned char>(jpeg[i + 1]) == 0xC0) {
      return i;
    }
  }
  return std::string::npos;
}

TEST(ImageIoPixelCap, HeaderGivesTheSizeWithoutDecoding) {
  ScopedMaxPixels unset(nullptr);
  TempDir dir;
  const cv::Mat image = SmoothImage(37, 50, CV_8UC3);
  WriteImage(dir.File("a.tiff"), image);
  WriteImage(dir.File("a.png"), image);
  WriteImage(dir.File("a.jpg"), image);
  for (const auto& [name, format] : std::vector<std::pair<std::string, std::string>>{
           {"a.tiff", "TIFF"}, {"a.png", "PNG"}, {"a.jpg", "JPEG"}}) {
    const ImageHeader header = ReadImageHeader(dir.File(name));
    EXPECT_EQ(header.format, format) << name;
    EXPECT_EQ(header.width, 50) << name;
    EXPECT_EQ(header.height, 37) << name;
  }
  // Only the signature and IHDR of the PNG: the header reads, the image does not.
  Spit(dir.File("head.png"), Slurp(dir.File("a.png")).substr(0, 33));
  EXPECT_EQ(ReadImageHeader(dir.File("head.png")).width, 50);
  EXPECT_TRUE(
      FailsWith([&] { ReadImage(dir.File("head.png")); }, dir.File("head.png"), "truncated PNG"));
  // A BMP's size comes from its own header too; other formats are left to OpenCV.
  WriteImage(dir.File("a.bmp"), image);
  EXPECT_EQ(ReadImageHeader(dir.File("a.bmp")).format, "BMP");
  EXPECT_EQ(ReadImageHeader(dir.File("a.bmp")).width, 50);
  EXPECT_EQ(ReadImageHeader(dir.File("a.bmp")).height, 37);
  Spit(dir.File("a.pgm"), "P5 4 3 255\n" + std::string(12, '\x80'));
  EXPECT_EQ(ReadImageHeader(dir.File("a.pgm")).format, "other");
  EXPECT_EQ(ReadImageHeader(dir.File("a.pgm")).width, 0);
}

TEST(ImageIoPixelCap, OversizedHeadersAreRefusedNamingSizeAndCap) {
  ScopedMaxPixels unset(nullptr);
  TempDir dir;
  const std::string expected =
      "60000 x 50000 px (3e+09 pixels) exceeds the pixel cap of 536870912 (FRINGE_MAX_PIXELS)";
  // PNG: IHDR patched (libpng would stop at the CRC, but the cap comes first).
  const cv::Mat small = SmoothImage(16, 16, CV_8UC1);
  WriteImage(dir.File("big.png"), small);
  std::string png = Slurp(dir.File("big.png"));
  SetBigEndian(&png, 16, 60000, 4);
  SetBigEndian(&png, 20, 50000, 4);
  Spit(dir.File("big.png"), png);
  // JPEG: the frame header patched (height, then width, after the length and precision).
  WriteImage(dir.File("big.jpg"), small);
  std::string jpeg = Slurp(dir.File("big.jpg"));
  const size_t sof = JpegFrameOffset(jpeg);
  ASSERT_NE(sof, std::string::npos);
  SetBigEndian(&jpeg, sof + 5, 50000, 2);
  SetBigEndian(&jpeg, sof + 7, 60000, 2);
  Spit(dir.File("big.jpg"), jpeg);
  // TIFF: a real header of that size (libtiff writes nothing but the directory and one strip).
  {
    TiffPtr tif(TIFFOpen(dir.File("big.tiff").c_str(), "w"));
    ASSERT_TRUE(tif);
    TIFFSetField(tif.get(), TIFFTAG_IMAGEWIDTH, 60000u);
    TIFFSetField(tif.get(), TIFFTAG_IMAGELENGTH, 50000u);
    TIFFSetField(tif.get(), TIFFTAG_BITSPERSAMPLE, 8);
    TIFFSetField(tif.get(), TIFFTAG_SAMPLESPERPIXEL, 1);
    TIFFSetField(tif.get(), TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
    TIFFSetField(tif.get(), TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE);
    TIFFSetField(tif.get(), TIFFTAG_ROWSPERSTRIP, 50000u);
    std::vector<uint8_t> row(16, 0);
    ASSERT_GT(TIFFWriteRawStrip(tif.get(), 0, row.data(), 16), 0);
    ASSERT_TRUE(TIFFWriteDirectory(tif.get()));
  }
  for (const std::string name : {"big.png", "big.jpg", "big.tiff"}) {
    const std::string path = dir.File(name);
    EXPECT_TRUE(FailsWith([&] { ReadImageHeader(path); }, path, expected)) << name;
    EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, expected)) << name;
    EXPECT_TRUE(FailsWith([&] { ReadImage(path + ":green"); }, path, expected)) << name;
  }
}

TEST(ImageIoPixelCap, EnvironmentSetsTheCap) {
  TempDir dir;
  const std::string path = dir.File("a.tiff");
  WriteImage(path, SmoothImage(20, 30, CV_16UC1));  // 600 pixels
  {
    ScopedMaxPixels unset(nullptr);
    EXPECT_EQ(MaxImagePixels(), kDefaultMaxPixels);
  }
  {
    ScopedMaxPixels empty("");
    EXPECT_EQ(MaxImagePixels(), kDefaultMaxPixels);
  }
  {
    ScopedMaxPixels exact("600");
    EXPECT_EQ(MaxImagePixels(), 600u);
    EXPECT_EQ(ReadImage(path).total(), 600u);
  }
  {
    ScopedMaxPixels lower("599");
    EXPECT_TRUE(
        FailsWith([&] { ReadImage(path); }, path,
                  "30 x 20 px (600 pixels) exceeds the pixel cap of 599 (FRINGE_MAX_PIXELS)"));
  }
  {
    ScopedMaxPixels largest("1099511627776");
    EXPECT_EQ(MaxImagePixels(), kMaxPixelsLimit);
  }
  for (const char* bad :
       {"abc", "0", "-5", "1e9", " 600", "600px", "1099511627777", "99999999999999999999999"}) {
    ScopedMaxPixels set(bad);
    try {
      MaxImagePixels();
      ADD_FAILURE() << "accepted " << bad;
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()).rfind(std::string("FRINGE_MAX_PIXELS = '") + bad + "'", 0),
                0u)
          << e.what();
      EXPECT_NE(std::string(e.what()).find("[1, 1099511627776]"), std::string::npos) << e.what();
    }
    EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "FRINGE_MAX_PIXELS = '")) << bad;
  }
}

// ---------------------------------------------------------------------------------------------
// JPEG (decoded with libjpeg) and BMP (checked before OpenCV decodes): damaged files are refused
// with the reason in the exception and nothing printed on stderr, sound ones read exactly as
// cv::imdecode(IMREAD_UNCHANGED) read them before.

// FailsWith, and nothing printed on stderr meanwhile (by OpenCV, libjpeg or anything else).
template <typename F>
::testing::AssertionResult FailsQuietlyWith(F read,
                                            const std::string& path,
                                            const std::string& reason) {
  ::testing::internal::CaptureStderr();
  ::testing::AssertionResult result = FailsWith(read, path, reason);
  const std::string printed = ::testing::internal::GetCapturedStderr();
  if (result && !printed.empty()) {
    return ::testing::AssertionFailure() << "printed on stderr: " << printed;
  }
  return result;
}

// What ReadImage gave when it handed the file to cv::imdecode(IMREAD_UNCHANGED): the decoded
// image, alpha dropped. Empty when OpenCV cannot decode it.
cv::Mat OpenCvDecode(const std::string& bytes) {
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat decoded = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  if (decoded.channels() == 4) cv::cvtColor(decoded, decoded, cv::COLOR_BGRA2BGR);
  return decoded;
}

// Reads `path` (holding `bytes`) with ReadImage and expects exactly OpenCV's decode of `bytes`,
// of `type`, with nothing printed on stderr.
::testing::AssertionResult ReadsAsOpenCv(const std::string& path,
                                         const std::string& bytes,
                                         int type) {
  ::testing::internal::CaptureStderr();
  const cv::Mat expected = OpenCvDecode(bytes);
  cv::Mat actual;
  std::string error;
  try {
    actual = ReadImage(path);
  } catch (const std::runtime_error& e) {
    error = e.what();
  }
  const std::string printed = ::testing::internal::GetCapturedStderr();
  if (!error.empty()) return ::testing::AssertionFailure() << "refused: " << error;
  if (!printed.empty()) return ::testing::AssertionFailure() << "printed on stderr: " << printed;
  if (expected.empty()) return ::testing::AssertionFailure() << "OpenCV cannot decode it";
  if (actual.type() != type) {
    return ::testing::AssertionFailure() << "type " << cv::typeToString(actual.type());
  }
  return BitExact(expected, actual);
}

// An image encoded by libjpeg itself: `samples` (CV_8UC1, CV_8UC3 or CV_8UC4) in `input` colour
// space order, stored as `stored` with the given sampling factors for the first component (the
// others 1 x 1).
struct JpegEncoding {
  J_COLOR_SPACE input = JCS_RGB;
  J_COLOR_SPACE stored = JCS_YCbCr;
  int h_sampling = 2;
  int v_sampling = 2;
  bool progressive = false;
  int restart_rows = 0;
};

std::string EncodeWithLibjpeg(const cv::Mat& samples, const JpegEncoding& e) {
  jpeg_compress_struct cinfo{};
  jpeg_error_mgr errors{};
  cinfo.err = jpeg_std_error(&errors);  // a test's own encoder may exit on error
  jpeg_create_compress(&cinfo);
  unsigned char* buffer = nullptr;
  unsigned long size = 0;
  jpeg_mem_dest(&cinfo, &buffer, &size);
  cinfo.image_width = static_cast<JDIMENSION>(samples.cols);
  cinfo.image_height = static_cast<JDIMENSION>(samples.rows);
  cinfo.input_components = samples.channels();
  cinfo.in_color_space = e.input;
  jpeg_set_defaults(&cinfo);
  jpeg_set_colorspace(&cinfo, e.stored);
  jpeg_set_quality(&cinfo, 90, TRUE);
  cinfo.comp_info[0].h_samp_factor = e.h_sampling;
  cinfo.comp_info[0].v_samp_factor = e.v_sampling;
  for (int c = 1; c < cinfo.num_components; ++c) {
    cinfo.comp_info[c].h_samp_factor = 1;
    cinfo.comp_info[c].v_samp_factor = 1;
  }
  if (e.progressive) jpeg_simple_progression(&cinfo);
  cinfo.restart_in_rows = e.restart_rows;
  jpeg_start_compress(&cinfo, TRUE);
  while (cinfo.next_scanline < cinfo.image_height) {
    JSAMPROW row =
        const_cast<uint8_t*>(samples.ptr<uint8_t>(static_cast<int>(cinfo.next_scanline)));
    jpeg_write_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_compress(&cinfo);
  jpeg_destroy_compress(&cinfo);
  std::string bytes(reinterpret_cast<const char*>(buffer), size);
  std::free(buffer);
  return bytes;
}

TEST(ImageIoJpeg, SoundJpegsReadBitIdenticallyToOpenCv) {
  TempDir dir;
  int count = 0;
  const auto check = [&](const std::string& what, const std::string& bytes, int type) {
    const std::string path = dir.File("sound_" + std::to_string(count++) + ".jpg");
    Spit(path, bytes);
    EXPECT_TRUE(ReadsAsOpenCv(path, bytes, type)) << what;
  };
  // Odd sizes (blocks and chroma cut by the edge); smooth and noisy content (seed 211).
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(7, 5), cv::Size(53, 37), cv::Size(17, 64)}) {
    for (const int type : {CV_8UC1, CV_8UC3}) {
      const std::string name = std::to_string(size.width) + "x" + std::to_string(size.height) +
                               " " + cv::typeToString(type);
      const cv::Mat smooth = SmoothImage(size.height, size.width, type);
      const cv::Mat noisy = RandomImage(size.height, size.width, type, 211);
      std::vector<uchar> encoded;
      for (const auto& [label, params] : std::vector<std::pair<std::string, std::vector<int>>>{
               {"q95", {cv::IMWRITE_JPEG_QUALITY, 95}},
               {"q40", {cv::IMWRITE_JPEG_QUALITY, 40}},
               {"progressive", {cv::IMWRITE_JPEG_PROGRESSIVE, 1}},
               {"optimized", {cv::IMWRITE_JPEG_OPTIMIZE, 1}},
               {"restarts", {cv::IMWRITE_JPEG_RST_INTERVAL, 2}}}) {
        for (const cv::Mat& image : {smooth, noisy}) {
          ASSERT_TRUE(cv::imencode(".jpg", image, encoded, params));
          check(name + " " + label, std::string(encoded.begin(), encoded.end()), type);
        }
      }
    }
  }
  // Layouts cv::imencode does not make: 4:4:4, 4:2:2 and 4:4:0 chroma, RGB stored as RGB, CMYK
  // and YCCK (converted to BGR as OpenCV converts them).
  const cv::Mat rgb = RandomImage(37, 53, CV_8UC3, 223);
  for (const auto& [h, v] : std::vector<std::pair<int, int>>{{1, 1}, {2, 1}, {1, 2}, {2, 2}}) {
    JpegEncoding e;
    e.h_sampling = h;
    e.v_sampling = v;
    check("YCbCr " + std::to_string(h) + "x" + std::to_string(v), EncodeWithLibjpeg(rgb, e),
          CV_8UC3);
  }
  JpegEncoding as_rgb;
  as_rgb.stored = JCS_RGB;
  as_rgb.h_sampling = 1;
  as_rgb.v_sampling = 1;
  check("stored as RGB", EncodeWithLibjpeg(rgb, as_rgb), CV_8UC3);
  const cv::Mat cmyk = RandomImage(29, 41, CV_8UC4, 227);
  for (const J_COLOR_SPACE stored : {JCS_CMYK, JCS_YCCK}) {
    JpegEncoding e;
    e.input = JCS_CMYK;
    e.stored = stored;
    e.progressive = stored == JCS_YCCK;
    check(stored == JCS_CMYK ? "CMYK" : "YCCK", EncodeWithLibjpeg(cmyk, e), CV_8UC3);
  }
}

TEST(ImageIoJpeg, CorruptEntropyDataIsRefusedNotDecoded) {
  TempDir dir;
  for (const int type : {CV_8UC1, CV_8UC3}) {
    const std::string path = dir.File("corrupt_" + cv::typeToString(type) + ".jpg");
    WriteImage(path, SmoothImage(96, 128, type));
    const std::string sound = Slurp(path);
    const std::string damaged = testing::CorruptJpegEntropyData(sound);
    Spit(path, damaged);
    // The markers are intact: every 0xff byte is where it was.
    for (size_t i = 0; i < sound.size(); ++i) {
      ASSERT_EQ(sound[i] == '\xff', damaged[i] == '\xff') << i;
    }
    EXPECT_NE(sound, damaged);
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path); }, path, "corrupt JPEG data: "))
        << cv::typeToString(type);
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path + ":gray"); }, path, "corrupt JPEG data: "));
    // The header is sound: ReadImageHeader does not decode, so it does not see the damage.
    EXPECT_EQ(ReadImageHeader(path).width, 128);
  }
}

// A warning about metadata (here an unknown JFIF revision, 2.01) leaves the pixels as written:
// the file is read, to the same pixels as without it.
TEST(ImageIoJpeg, MetadataWarningsDoNotRefuseTheFile) {
  TempDir dir;
  WriteImage(dir.File("sound.jpg"), SmoothImage(40, 56, CV_8UC3));
  const std::string sound = Slurp(dir.File("sound.jpg"));
  const size_t jfif = sound.find(std::string("JFIF\0", 5));
  ASSERT_NE(jfif, std::string::npos);
  std::string revised = sound;
  revised[jfif + 5] = 2;  // the major revision
  Spit(dir.File("revised.jpg"), revised);
  const cv::Mat expected = ReadImage(dir.File("sound.jpg"));
  cv::Mat read;
  ::testing::internal::CaptureStderr();
  EXPECT_NO_THROW(read = ReadImage(dir.File("revised.jpg")));
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  ASSERT_EQ(read.size(), expected.size());
  EXPECT_EQ(cv::norm(read, expected, cv::NORM_INF), 0.0);
}

TEST(ImageIoJpeg, LibjpegErrorsAreRefusedWithItsMessage) {
  TempDir dir;
  WriteImage(dir.File("a.jpg"), SmoothImage(16, 24, CV_8UC3));
  const std::string sound = Slurp(dir.File("a.jpg"));
  const size_t sof = JpegFrameOffset(sound);
  ASSERT_NE(sof, std::string::npos);
  // 12-bit samples: this libjpeg decodes 8-bit only.
  std::string twelve_bit = sound;
  twelve_bit[sof + 4] = 12;
  Spit(dir.File("twelve_bit.jpg"), twelve_bit);
  EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(dir.File("twelve_bit.jpg")); },
                               dir.File("twelve_bit.jpg"),
                               "corrupt or unsupported JPEG: Unsupported JPEG data precision 12"));
  // Two colour components: neither gray nor colour.
  JpegEncoding two_components;
  two_components.input = JCS_UNKNOWN;
  two_components.stored = JCS_UNKNOWN;
  Spit(dir.File("two.jpg"), EncodeWithLibjpeg(RandomImage(8, 8, CV_8UC2, 263), two_components));
  EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(dir.File("two.jpg")); }, dir.File("two.jpg"),
                               "unsupported JPEG: 2 colour components"));
  // A frame header whose component count runs past its length.
  std::string bogus = sound;
  bogus[sof + 9] = 100;
  Spit(dir.File("bogus.jpg"), bogus);
  EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(dir.File("bogus.jpg")); }, dir.File("bogus.jpg"),
                               "corrupt or unsupported JPEG: "));
}

TEST(ImageIoJpeg, EveryCutIsRefusedQuietly) {
  TempDir dir;
  const std::string path = dir.File("cut.jpg");
  WriteImage(path, RandomImage(24, 40, CV_8UC3, 229));
  const std::string sound = Slurp(path);
  for (size_t n = 1; n < sound.size(); n += 7) {
    Spit(path, sound.substr(0, n));
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path); }, path, "JPEG")) << n << " bytes";
  }
}

TEST(ImageIoRealData, JpegAndBmpFilesReadAsOpenCvReadThem) {
  // The PeGS frame (a camera JPEG) and pepe's BMPs, see ImageIoRealData above.
  for (const std::string name : {"pegs/pegs_step09-0001.jpg", "pepe/test_circles_1.bmp",
                                 "pepe/test_circles_2.bmp", "pepe/test_circles_3.bmp"}) {
    const std::string path = TestDataDir() + "/" + name;
    ASSERT_TRUE(fs::exists(path)) << path << " missing: the real test images ship in tests/data";
    const std::string bytes = Slurp(path);
    EXPECT_TRUE(ReadsAsOpenCv(path, bytes, OpenCvDecode(bytes).type())) << name;
  }
}

// A BMP written byte by byte: 14-byte file header, 40-byte BITMAPINFOHEADER (or `dib_bytes` of
// it, zero-padded), `palette`, then `data` at bfOffBits.
struct BmpSpec {
  int32_t width = 5;
  int32_t height = 3;  // negative: top-down
  uint16_t planes = 1;
  uint16_t bits = 24;
  uint32_t compression = 0;
  uint32_t dib_bytes = 40;
  uint32_t colours_used = 0;
  std::string palette;  // 4 bytes (B, G, R, 0) an entry
  std::string data;     // the pixel data
};

void SetLittleEndian(std::string* bytes, size_t at, uint32_t value, int n) {
  for (int i = 0; i < n; ++i) (*bytes)[at + i] = static_cast<char>(value >> (8 * i));
}

std::string MakeBmp(const BmpSpec& s) {
  std::string bmp(14 + 40, '\0');
  const uint32_t offset = 14 + s.dib_bytes + static_cast<uint32_t>(s.palette.size());
  bmp[0] = 'B';
  bmp[1] = 'M';
  SetLittleEndian(&bmp, 2, offset + static_cast<uint32_t>(s.data.size()), 4);
  SetLittleEndian(&bmp, 10, offset, 4);
  SetLittleEndian(&bmp, 14, s.dib_bytes, 4);
  SetLittleEndian(&bmp, 18, static_cast<uint32_t>(s.width), 4);
  SetLittleEndian(&bmp, 22, static_cast<uint32_t>(s.height), 4);
  SetLittleEndian(&bmp, 26, s.planes, 2);
  SetLittleEndian(&bmp, 28, s.bits, 2);
  SetLittleEndian(&bmp, 30, s.compression, 4);
  SetLittleEndian(&bmp, 46, s.colours_used, 4);
  // The DIB header as long as it says, zero-padded; cut short when it claims to be shorter than
  // its fields (but for its own size), and kept at 40 bytes when it claims more than a file of
  // this test holds.
  if (s.dib_bytes <= (1u << 16)) bmp.resize(14 + std::max<uint32_t>(s.dib_bytes, 4), '\0');
  return bmp + s.palette + s.data;
}

// Bytes from a list of values in [0, 255].
std::string Bytes(std::initializer_list<int> values) {
  std::string bytes;
  for (const int v : values) bytes += static_cast<char>(v);
  return bytes;
}

// A palette of `entries` colours (B, G, R, 0), gray or coloured (seed 233).
std::string Palette(int entries, bool gray) {
  std::string palette;
  cv::RNG rng(233);
  for (int i = 0; i < entries; ++i) {
    const int level = entries == 1 ? 0 : i * 255 / (entries - 1);
    for (int c = 0; c < 3; ++c) {
      palette += static_cast<char>(gray ? level : rng.uniform(0, 256));
    }
    palette += '\0';
  }
  return palette;
}

// `rows` rows of random bytes (seed 239), each `row_bytes` long.
std::string RandomRows(int rows, size_t row_bytes) {
  std::string data(rows * row_bytes, '\0');
  cv::RNG rng(239);
  for (char& c : data) c = static_cast<char>(rng.uniform(0, 256));
  return data;
}

TEST(ImageIoBmp, SoundBmpsReadAsOpenCvReadsThem) {
  TempDir dir;
  int count = 0;
  const auto check = [&](const std::string& what, const std::string& bytes, int type) {
    const std::string path = dir.File("sound_" + std::to_string(count++) + ".bmp");
    Spit(path, bytes);
    EXPECT_TRUE(ReadsAsOpenCv(path, bytes, type)) << what;
  };
  // OpenCV's own writer, odd widths (rows padded to 4 bytes).
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(5, 3), cv::Size(53, 37)}) {
    for (const int type : {CV_8UC1, CV_8UC3}) {
      std::vector<uchar> encoded;
      ASSERT_TRUE(cv::imencode(".bmp", RandomImage(size.height, size.width, type, 241), encoded));
      check("written by OpenCV " + cv::typeToString(type),
            std::string(encoded.begin(), encoded.end()), type);
    }
  }
  // Hand-made layouts: every bit count OpenCV reads, top-down, bit fields, an OS/2 header.
  const auto row_bytes = [](int width, int bits) {
    return static_cast<size_t>((width * bits + 31) / 32 * 4);
  };
  for (const int bits : {1, 4, 8, 16, 24, 32}) {
    BmpSpec s;
    s.width = 7;
    s.height = bits == 24 ? -3 : 3;  // 24-bit: top-down
    s.bits = static_cast<uint16_t>(bits);
    if (bits <= 8) s.palette = Palette(1 << bits, false);
    s.data = RandomRows(3, row_bytes(s.width, bits));
    check(std::to_string(bits) + "-bit", MakeBmp(s), CV_8UC3);
  }
  {
    BmpSpec s;  // a gray palette reads as gray, colours used given
    s.bits = 8;
    s.colours_used = 200;
    s.palette = Palette(200, true);
    s.data = RandomRows(3, row_bytes(s.width, 8));
    check("8-bit gray palette", MakeBmp(s), CV_8UC1);
  }
  for (const uint32_t green : {0x3e0u, 0x7e0u}) {
    BmpSpec s;  // 16-bit bit fields, 5-5-5 and 5-6-5
    s.bits = 16;
    s.compression = 3;
    s.palette = std::string(12, '\0');  // the masks follow the header
    SetLittleEndian(&s.palette, 0, green == 0x3e0 ? 0x7c00 : 0xf800, 4);
    SetLittleEndian(&s.palette, 4, green, 4);
    SetLittleEndian(&s.palette, 8, 0x1f, 4);
    s.data = RandomRows(3, row_bytes(s.width, 16));
    check("16-bit bit fields", MakeBmp(s), CV_8UC3);
  }
  {
    BmpSpec s;  // 32-bit bit fields in a BITMAPV4HEADER: read with alpha, which is dropped
    s.bits = 32;
    s.compression = 3;
    s.dib_bytes = 108;
    s.data = RandomRows(3, row_bytes(s.width, 32));
    std::string bmp = MakeBmp(s);
    SetLittleEndian(&bmp, 54, 0x00ff0000, 4);  // the red, green, blue and alpha masks
    SetLittleEndian(&bmp, 58, 0x0000ff00, 4);
    SetLittleEndian(&bmp, 62, 0x000000ff, 4);
    SetLittleEndian(&bmp, 66, 0xff000000, 4);
    check("32-bit bit fields", bmp, CV_8UC3);
  }
  {
    // OS/2 BITMAPCOREHEADER: 16-bit sizes, 3-byte palette entries.
    std::string bmp(26, '\0');
    bmp[0] = 'B';
    bmp[1] = 'M';
    SetLittleEndian(&bmp, 10, 26 + 16 * 3, 4);
    SetLittleEndian(&bmp, 14, 12, 4);
    SetLittleEndian(&bmp, 18, 9, 2);
    SetLittleEndian(&bmp, 20, 4, 2);
    SetLittleEndian(&bmp, 22, 1, 2);
    SetLittleEndian(&bmp, 24, 4, 2);
    bmp += RandomRows(1, 16 * 3) + RandomRows(4, row_bytes(9, 4));
    check("OS/2 4-bit", bmp, CV_8UC1);  // OpenCV reads OS/2 bitmaps as gray, whatever the palette
  }
}

TEST(ImageIoBmp, TruncatedPixelDataIsRefusedNamingTheSizes) {
  TempDir dir;
  for (const int type : {CV_8UC1, CV_8UC3}) {
    const std::string path = dir.File("cut_" + cv::typeToString(type) + ".bmp");
    WriteImage(path, RandomImage(37, 53, type, 251));
    const std::string sound = Slurp(path);
    const size_t offset = static_cast<unsigned char>(sound[10]) |
                          static_cast<size_t>(static_cast<unsigned char>(sound[11])) << 8;
    const size_t row_bytes = (53 * (type == CV_8UC1 ? 8 : 24) + 31) / 32 * 4;
    ASSERT_EQ(sound.size(), offset + 37 * row_bytes);
    const size_t half = offset + 37 * row_bytes / 2;
    Spit(path, sound.substr(0, half));
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path); }, path,
                                 "truncated BMP: " + std::to_string(half) +
                                     " bytes, its header needs " + std::to_string(sound.size())));
    // One byte short is short.
    Spit(path, sound.substr(0, sound.size() - 1));
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path); }, path, "truncated BMP"));
    // The header alone still reads (ReadImageHeader does not look at the pixels).
    EXPECT_EQ(ReadImageHeader(path).format, "BMP");
    EXPECT_EQ(ReadImageHeader(path).width, 53);
    EXPECT_EQ(ReadImageHeader(path).height, 37);
  }
  // Every cut of a small gray BMP, headers and palette included: refused, quietly.
  const std::string path = dir.File("small.bmp");
  WriteImage(path, RandomImage(3, 5, CV_8UC1, 257));
  const std::string sound = Slurp(path);
  for (size_t n = 2; n < sound.size(); ++n) {
    Spit(path, sound.substr(0, n));
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path); }, path, "truncated BMP")) << n;
  }
}

TEST(ImageIoBmp, ImpossibleHeadersAreRefusedByName) {
  ScopedMaxPixels unset(nullptr);
  TempDir dir;
  BmpSpec base;
  base.data = RandomRows(3, 16);
  struct Case {
    std::string name;
    std::function<void(BmpSpec*)> change;
    std::string reason;
  };
  const std::vector<Case> cases = {
      {"zero_width", [](BmpSpec* s) { s->width = 0; }, "corrupt BMP: a width of 0 px"},
      {"negative_width", [](BmpSpec* s) { s->width = -5; }, "corrupt BMP: a width of -5 px"},
      {"zero_height", [](BmpSpec* s) { s->height = 0; }, "corrupt BMP: a height of 0 px"},
      {"min_height", [](BmpSpec* s) { s->height = INT32_MIN; },
       "corrupt BMP: a height of -2147483648 px"},
      {"planes", [](BmpSpec* s) { s->planes = 3; }, "corrupt BMP: 3 colour planes (must be 1)"},
      {"two_bits", [](BmpSpec* s) { s->bits = 2; },
       "unsupported BMP: 2 bits per pixel with compression none"},
      {"rle_24", [](BmpSpec* s) { s->compression = 1; },
       "unsupported BMP: 24 bits per pixel with compression RLE8"},
      {"jpeg_inside", [](BmpSpec* s) { s->compression = 4; }, "unsupported BMP: compression JPEG"},
      {"compression_99", [](BmpSpec* s) { s->compression = 99; },
       "unsupported BMP: compression 99"},
      {"dib_20", [](BmpSpec* s) { s->dib_bytes = 20; }, "corrupt BMP: a DIB header of 20 bytes"},
      {"dib_0", [](BmpSpec* s) { s->dib_bytes = 0; }, "corrupt BMP: a DIB header of 0 bytes"},
      {"dib_huge", [](BmpSpec* s) { s->dib_bytes = 0x80000000u; },
       "corrupt BMP: a DIB header of 2147483648 bytes"},
      {"dib_past_end", [](BmpSpec* s) { s->dib_bytes = 0x7fffffffu; },
       "its header needs 2147483661"},
      {"palette_300",
       [](BmpSpec* s) {
         s->bits = 8;
         s->colours_used = 300;
       },
       "corrupt BMP: a palette of 300 colours (at most 256)"},
      {"palette_cut",
       [](BmpSpec* s) {
         s->bits = 8;
         s->data.clear();
         s->palette = Palette(100, true);  // of the 256 the header implies
       },
       "truncated BMP: 454 bytes, its header needs 1078"},
      {"masks_16",
       [](BmpSpec* s) {
         s->bits = 16;
         s->compression = 3;
         s->palette = std::string(12, '\xff');
       },
       "unsupported BMP: 16-bit bit fields with masks red 0xffffffff"},
      {"huge",
       [](BmpSpec* s) {
         s->width = 100000;
         s->height = -100000;
       },
       "100000 x 100000 px (1e+10 pixels) exceeds the pixel cap"},
  };
  for (const Case& c : cases) {
    BmpSpec s = base;
    c.change(&s);
    const std::string path = dir.File(c.name + ".bmp");
    Spit(path, MakeBmp(s));
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path); }, path, c.reason)) << c.name;
    EXPECT_TRUE(FailsQuietlyWith([&] { ReadImageHeader(path); }, path, c.reason)) << c.name;
  }
  // The pixel data's offset past the end of the file.
  std::string far = MakeBmp(base);
  SetLittleEndian(&far, 10, 1000, 4);
  Spit(dir.File("far.bmp"), far);
  EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(dir.File("far.bmp")); }, dir.File("far.bmp"),
                               "truncated BMP: 102 bytes, its header needs 1048"));
}

// RLE8 and RLE4 streams of an 8 x 4 image using every code: runs, literal runs (odd and even),
// end of line (also where a run already ended the row), a delta, end of bitmap.
std::string Rle8Stream() {
  // Row 0: a run, a literal of 3 (padded to 4 bytes), a run that ends the row (0x02, 0x07), then
  // an end of line, void after a full row.
  return Bytes({0x03, 0x05, 0x00, 0x03, 0x0a, 0x0b, 0x0c, 0x00,
                0x02, 0x07, 0x00, 0x00,              // row 0 (see above)
                0x04, 0x01, 0x00, 0x02, 0x02, 0x01,  // row 1: run, delta (2, 1) to row 2
                0x02, 0x09,                          // row 2, columns 6-7
                0x00, 0x04, 0x01, 0x02, 0x03, 0x04, 0x00, 0x00,  // row 3: literal, end of line
                0x00, 0x01});                                    // end of bitmap (not read)
}

std::string Rle4Stream() {
  return Bytes({0x03, 0x56, 0x00, 0x03, 0xab, 0xc0, 0x02, 0x77, 0x00, 0x00,  // row 0
                0x04, 0x11, 0x00, 0x02, 0x02, 0x01, 0x02, 0x99, 0x00, 0x00,  // row 1: a delta
                0x08, 0xab, 0x00, 0x00,                                      // row 2
                0x00, 0x04, 0x12, 0x34, 0x00, 0x01});  // row 3: literal, end of bitmap
}

BmpSpec RleSpec(bool rle8, const std::string& stream) {
  BmpSpec s;
  s.width = 8;
  s.height = 4;
  s.bits = rle8 ? 8 : 4;
  s.compression = rle8 ? 1 : 2;
  s.palette = Palette(rle8 ? 256 : 16, rle8);
  s.data = stream;
  return s;
}

TEST(ImageIoBmp, RleIsCheckedAsOpenCvReadsIt) {
  TempDir dir;
  for (const bool rle8 : {true, false}) {
    const std::string kind = rle8 ? "RLE8" : "RLE4";
    const std::string path = dir.File(kind + ".bmp");
    const std::string sound = MakeBmp(RleSpec(rle8, rle8 ? Rle8Stream() : Rle4Stream()));
    Spit(path, sound);
    EXPECT_TRUE(ReadsAsOpenCv(path, sound, rle8 ? CV_8UC1 : CV_8UC3)) << kind;
    // Every cut: read as OpenCV reads it (the codes it never reads are gone), or refused as
    // truncated; nothing printed either way.
    const size_t header = sound.size() - (rle8 ? Rle8Stream() : Rle4Stream()).size();
    int refused = 0;
    for (size_t n = header; n < sound.size(); ++n) {
      const std::string cut = sound.substr(0, n);
      Spit(path, cut);
      ::testing::internal::CaptureStderr();
      try {
        const cv::Mat image = ReadImage(path);
        EXPECT_TRUE(BitExact(OpenCvDecode(cut), image)) << kind << " " << n;
      } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("truncated BMP: " + std::to_string(n) +
                                             " bytes, its " + kind + " data ends after"),
                  std::string::npos)
            << e.what();
        ++refused;
      }
      EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << kind << " " << n;
    }
    EXPECT_GE(refused, static_cast<int>(sound.size() - header) - 4) << kind;
  }
  // A run past the end of its row.
  const std::string path = dir.File("overrun.bmp");
  Spit(path, MakeBmp(RleSpec(true, std::string("\x09\x01\x00\x01", 4))));
  EXPECT_TRUE(FailsQuietlyWith([&] { ReadImage(path); }, path,
                               "corrupt BMP: its RLE8 data at byte 1078 puts 9 pixels from "
                               "column 0 into a row of 8"));
  // Deltas that go nowhere, then the end of the file: the decoder would read on.
  std::string stuck;
  for (int i = 0; i < 100; ++i) stuck += std::string("\x00\x02\x00\x00", 4);
  Spit(path, MakeBmp(RleSpec(true, stuck)));
  EXPECT_TRUE(
      FailsQuietlyWith([&] { ReadImage(path); }, path,
                       "truncated BMP: 1478 bytes, its RLE8 data ends after 0 of its 4 rows"));
}

// ---------------------------------------------------------------------------------------------
// Write errors.

TEST(ImageIoErrors, WriteToMissingFolder) {
  TempDir dir;
  const std::string folder = dir.File("absent");
  for (const std::string name : {"/a.tiff", "/a.png"}) {
    const std::string path = folder + name;
    EXPECT_TRUE(FailsWith([&] { WriteImage(path, RandomImage(4, 4, CV_8UC1, 1)); }, path,
                          "does not exist"));
  }
  EXPECT_FALSE(fs::exists(folder));
}

TEST(ImageIoErrors, RejectedWriteLeavesExistingFileUntouched) {
  TempDir dir;
  struct Case {
    std::string name;
    cv::Mat image;
    std::string reason;
  };
  const std::vector<Case> cases = {
      {"a.tiff", cv::Mat(), "empty image"},
      {"a.png", cv::Mat(), "empty image"},
      {"a.tiff", cv::Mat(3, 3, CV_64FC1, cv::Scalar(0)), "64FC1"},
      {"a.tiff", cv::Mat(3, 3, CV_8UC2, cv::Scalar(0)), "8UC2"},
      {"a.tiff", cv::Mat(3, 3, CV_32FC3, cv::Scalar(0)), "32FC3"},
      {"a.png", cv::Mat(3, 3, CV_32FC1, cv::Scalar(0)), "32FC1"},
      {"a.jpg", cv::Mat(3, 3, CV_16UC1, cv::Scalar(0)), "16UC1"},
      {"a.bmp", cv::Mat(3, 3, CV_16UC3, cv::Scalar(0)), "16UC3"},
      {"a.gif", cv::Mat(3, 3, CV_8UC1, cv::Scalar(0)), "unknown image format '.gif'"},
      {"noextension", cv::Mat(3, 3, CV_8UC1, cv::Scalar(0)), "no file extension"},
  };
  for (const Case& c : cases) {
    const std::string path = dir.File(c.name);
    const std::string old_bytes = "previous contents of " + c.name;
    Spit(path, old_bytes);
    EXPECT_TRUE(FailsWith([&] { WriteImage(path, c.image); }, path, c.reason)) << c.name;
    EXPECT_EQ(Slurp(path), old_bytes) << c.name;
    for (const std::string& entry : Entries(dir.path())) {
      EXPECT_EQ(entry.find(".tmp"), std::string::npos) << entry;
    }
  }
}

}  // namespace
}  // namespace fringe
