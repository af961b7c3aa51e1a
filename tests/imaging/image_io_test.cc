#include "imaging/image_io.h"

#include <gtest/gtest.h>
#include <tiffio.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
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

#include "tests/testing/test_util.h"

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

std::string SharedDataDir() { return FRINGE_SHARED_DATA_DIR; }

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
  const std::string path = SharedDataDir() + "/real/pegs_step09-0001.jpg";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not present";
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
  const std::string path = SharedDataDir() + "/pepe/test_circles_1.bmp";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not present";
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

// fuzz_tiff found it (fuzz/regressions.md): a 20 x 18 PackBits TIFF whose tiles are 134217744 x
// 16 pixels. The tile buffer (2 GiB) was allocated before a byte was decoded; now the tile, like
// the image, is refused by the reader's cap before anything is allocated.
TEST(ImageIoErrors, HugeTilesAreRefusedBeforeAllocating) {
  TempDir dir;
  const std::string path = dir.File("huge_tiles.tif");
  Spit(path, std::string("\x49\x49\x2a\x00\x08\x00\x00\x00\x0c\x00\x00\x01\x04\x00\x01\x00"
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
                         190));
  EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path,
                        "unsupported TIFF: tiles of 134217744 x 16 pixels (2147483904 bytes) are "
                        "above the reader's cap of 536870912 bytes"));
}

// ---------------------------------------------------------------------------------------------
// The pixel cap (issue 17): checked from the header, before any pixel is allocated.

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
  // A BMP is left to OpenCV: no size from the header.
  WriteImage(dir.File("a.bmp"), image);
  EXPECT_EQ(ReadImageHeader(dir.File("a.bmp")).format, "other");
  EXPECT_EQ(ReadImageHeader(dir.File("a.bmp")).width, 0);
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
