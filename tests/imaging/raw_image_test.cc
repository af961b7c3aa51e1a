// Camera raw through LibRaw (imaging/image_io.h): DNGs that the test writes with libtiff from a
// known linear image, read back through ReadImage; and the bias that a camera's JPEG (gamma and
// compression) puts on per-grain G^2, measured on a render saved both ways (docs/detect.md,
// "Camera raw, JPEG and G²").
#include <gtest/gtest.h>
#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "imaging/grain_circle.h"
#include "imaging/grain_g2.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::Slurp;
using testing::Spit;
using testing::TempDir;

// ---------------------------------------------------------------------------------------------
// A DNG writer for the tests: libtiff knows the DNG tags (tif_dirinfo.c), so plain TIFFSetField
// writes them.

constexpr uint16_t kPhotometricLinearRaw = 34892;  // DNG 1.4, §"PhotometricInterpretation"

enum class DngLayout {
  kLinearRaw,  // 3 samples per pixel (RGB), already demosaiced
  kBayer,      // 1 sample per pixel, RGGB colour filter array
  kMonochrome  // LinearRaw with 1 sample per pixel
};

struct DngSpec {
  DngLayout layout = DngLayout::kLinearRaw;
  std::vector<float> as_shot_neutral;  // empty: no AsShotNeutral tag (no camera white balance)
  uint32_t white_level = 65535;
  uint16_t orientation = ORIENTATION_TOPLEFT;
  bool ifd_first = false;  // write the IFD before the pixels (libtiff's default is after)
};

// Writes `rgb` (CV_16UC3 in OpenCV's BGR order, or CV_16UC1 for kMonochrome) as a DNG: the image
// itself for kLinearRaw/kMonochrome, or its RGGB mosaic (each pixel keeps the one channel its
// filter passes) for kBayer. The first IFD is the raw image itself, one row per strip.
void WriteDng(const std::string& path, const cv::Mat& rgb, const DngSpec& spec) {
  const bool bayer = spec.layout == DngLayout::kBayer;
  const int samples = spec.layout == DngLayout::kLinearRaw ? 3 : 1;
  ASSERT_EQ(rgb.type(), spec.layout == DngLayout::kMonochrome ? CV_16UC1 : CV_16UC3);
  TIFF* tif = TIFFOpen(path.c_str(), "w");
  ASSERT_NE(tif, nullptr) << path;
  const uint8_t dng_version[4] = {1, 4, 0, 0};
  const uint8_t dng_backward_version[4] = {1, 1, 0, 0};
  // XYZ-to-camera of a typical colour camera, as real DNGs carry. The reader does no colour
  // conversion (raw colour), but from this matrix LibRaw derives daylight white-balance
  // multipliers other than 1 for a file without AsShotNeutral, which the reader must not apply:
  // with the identity matrix that mistake would go unseen.
  const float colour_matrix[9] = {0.70f, -0.20f, -0.05f, -0.40f, 1.20f,
                                  0.20f, -0.10f, 0.20f,  0.60f};
  bool ok =
      TIFFSetField(tif, TIFFTAG_SUBFILETYPE, 0) &&
      TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(rgb.cols)) &&
      TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(rgb.rows)) &&
      TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 16) &&
      TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, samples) &&
      TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, bayer ? PHOTOMETRIC_CFA : kPhotometricLinearRaw) &&
      TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) &&
      TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_NONE) &&
      TIFFSetField(tif, TIFFTAG_ORIENTATION, spec.orientation) &&
      TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, 1) && TIFFSetField(tif, TIFFTAG_MAKE, "Fringe") &&
      TIFFSetField(tif, TIFFTAG_MODEL, "raw_image_test") &&
      TIFFSetField(tif, TIFFTAG_DNGVERSION, dng_version) &&
      TIFFSetField(tif, TIFFTAG_DNGBACKWARDVERSION, dng_backward_version) &&
      TIFFSetField(tif, TIFFTAG_UNIQUECAMERAMODEL, "Fringe raw_image_test") &&
      TIFFSetField(tif, TIFFTAG_COLORMATRIX1, 9, colour_matrix) &&
      TIFFSetField(tif, TIFFTAG_CALIBRATIONILLUMINANT1, 21) &&  // D65
      TIFFSetField(tif, TIFFTAG_WHITELEVEL, 1, &spec.white_level);
  if (!spec.as_shot_neutral.empty()) {
    ok = ok && TIFFSetField(tif, TIFFTAG_ASSHOTNEUTRAL, 3, spec.as_shot_neutral.data());
  }
  if (bayer) {
    const uint16_t repeat[2] = {2, 2};
    const uint8_t pattern[4] = {0, 1, 1, 2};  // R G / G B
    const uint8_t plane_colours[3] = {0, 1, 2};
    ok = ok && TIFFSetField(tif, TIFFTAG_CFAREPEATPATTERNDIM, repeat) &&
         TIFFSetField(tif, TIFFTAG_CFAPATTERN, 4, pattern) &&
         TIFFSetField(tif, TIFFTAG_CFAPLANECOLOR, 3, plane_colours) &&
         TIFFSetField(tif, TIFFTAG_CFALAYOUT, 1);
  }
  ASSERT_TRUE(ok) << path;
  if (spec.ifd_first) {
    ASSERT_TRUE(TIFFCheckpointDirectory(tif)) << path;
  }
  std::vector<uint16_t> row(static_cast<size_t>(rgb.cols) * samples);
  for (int y = 0; y < rgb.rows; ++y) {
    const uint16_t* in = rgb.ptr<uint16_t>(y);
    for (int x = 0; x < rgb.cols; ++x) {
      if (spec.layout == DngLayout::kMonochrome) {
        row[x] = in[x];
      } else if (bayer) {
        const int rgb_index = (y % 2 == 0) ? (x % 2 == 0 ? 0 : 1) : (x % 2 == 0 ? 1 : 2);
        row[x] = in[3 * x + (2 - rgb_index)];  // BGR in memory
      } else {
        for (int c = 0; c < 3; ++c) row[3 * x + c] = in[3 * x + (2 - c)];
      }
    }
    ASSERT_EQ(TIFFWriteScanline(tif, row.data(), static_cast<uint32_t>(y), 0), 1) << path;
  }
  ASSERT_TRUE(TIFFWriteDirectory(tif)) << path;
  TIFFClose(tif);
}

// The known image: three linear ramps in different directions, so that each channel is
// recognisable and a gamma or a gain shows as curvature or a wrong slope. BGR in memory; values
// span ~1000-51000 of 65535 (no clipping).
cv::Mat KnownRamps(int rows, int cols) {
  cv::Mat image(rows, cols, CV_16UC3);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const double red = 1000.0 + 50000.0 * x / (cols - 1);
      const double green = 3000.0 + 47000.0 * y / (rows - 1);
      const double blue = 800.0 + 22000.0 * (x + y) / (rows + cols - 2);
      image.at<cv::Vec3w>(y, x) = cv::Vec3w(static_cast<uint16_t>(std::lround(blue)),
                                            static_cast<uint16_t>(std::lround(green)),
                                            static_cast<uint16_t>(std::lround(red)));
    }
  }
  return image;
}

// The largest |a - b| over the pixels at least `border` px from the edge.
double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b, int border) {
  const cv::Rect inner(border, border, a.cols - 2 * border, a.rows - 2 * border);
  cv::Mat a64;
  cv::Mat b64;
  a(inner).convertTo(a64, CV_64F);
  b(inner).convertTo(b64, CV_64F);
  return cv::norm(a64, b64, cv::NORM_INF);
}

// Least-squares line through (x_i, y_i): R^2 of the fit and the largest |residual|.
struct LineFit {
  double slope = 0.0;
  double r_squared = 0.0;
  double max_residual = 0.0;
};
LineFit FitLine(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  LineFit fit;
  fit.slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  const double intercept = (sy - fit.slope * sx) / n;
  double ss_res = 0, ss_tot = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double residual = y[i] - (intercept + fit.slope * x[i]);
    ss_res += residual * residual;
    ss_tot += (y[i] - sy / n) * (y[i] - sy / n);
    fit.max_residual = std::max(fit.max_residual, std::abs(residual));
  }
  fit.r_squared = 1.0 - ss_res / ss_tot;
  return fit;
}

std::string ErrorOf(const std::string& reference) {
  try {
    ReadImage(reference);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "no error";
}

// LibRaw's only arithmetic on a LinearRaw DNG with white level 65535, black 0 and unit white
// balance is its integer scaling by 65535 / 65535 and the linear output curve: the result is the
// written value, give or take the curve's rounding of one level.
constexpr double kLinearRawTolLevels = 1.0;

// ---------------------------------------------------------------------------------------------
// LinearRaw DNG.

TEST(RawImage, LinearDngReadsBackTheWrittenImage) {
  TempDir dir;
  const cv::Mat known = KnownRamps(48, 64);
  WriteDng(dir.File("linear.dng"), known, {});
  const cv::Mat image = ReadImage(dir.File("linear.dng"));
  ASSERT_EQ(image.type(), CV_16UC3);
  ASSERT_EQ(image.size(), known.size());
  EXPECT_LE(MaxAbsDiff(image, known, 0), kLinearRawTolLevels);
}

TEST(RawImage, RampStaysAStraightLine) {
  // No gamma: a gamma of 1/2.2 would bend a ramp from 3000 to 50000 levels by ~9000 levels
  // in the middle; a straight line allows the one-level rounding only.
  TempDir dir;
  const cv::Mat known = KnownRamps(48, 64);
  WriteDng(dir.File("ramp.dng"), known, {});
  const cv::Mat green = ReadImage(dir.File("ramp.dng:green"));
  ASSERT_EQ(green.type(), CV_16UC1);
  std::vector<double> rows;
  std::vector<double> values;
  for (int y = 0; y < green.rows; ++y) {
    rows.push_back(y);
    values.push_back(green.at<uint16_t>(y, 20));
  }
  const LineFit fit = FitLine(rows, values);
  EXPECT_NEAR(fit.slope, 47000.0 / 47, 0.01) << "written slope: 1000 levels per row";
  EXPECT_GT(fit.r_squared, 1.0 - 1e-9);
  EXPECT_LE(fit.max_residual, kLinearRawTolLevels);
}

TEST(RawImage, ChannelSelectionGivesThePlanes) {
  TempDir dir;
  const cv::Mat known = KnownRamps(48, 64);
  WriteDng(dir.File("planes.dng"), known, {});
  const char* names[3] = {"blue", "green", "red"};
  for (int c = 0; c < 3; ++c) {
    cv::Mat expected;
    cv::extractChannel(known, expected, c);
    const cv::Mat plane = ReadImage(dir.File("planes.dng:") + names[c]);
    ASSERT_EQ(plane.type(), CV_16UC1) << names[c];
    EXPECT_LE(MaxAbsDiff(plane, expected, 0), kLinearRawTolLevels) << names[c];
  }
  cv::Mat expected_gray;
  cv::cvtColor(known, expected_gray, cv::COLOR_BGR2GRAY);
  const cv::Mat gray = ReadImage(dir.File("planes.dng:gray"));
  ASSERT_EQ(gray.type(), CV_16UC1);
  EXPECT_LE(MaxAbsDiff(gray, expected_gray, 0), kLinearRawTolLevels + 1.0);  // + gray rounding
}

TEST(RawImage, AsShotWhiteBalanceIsApplied) {
  // AsShotNeutral (0.5, 1, 0.8) is the camera's multipliers (2, 1, 1.25): red doubles, green
  // stays, blue gains a quarter (the smallest multiplier is normalised to 1). Without the tag,
  // no white balance: the image as written.
  TempDir dir;
  const cv::Mat known = KnownRamps(48, 64) / 2;  // room for the gain of 2 below 65535
  DngSpec spec;
  spec.as_shot_neutral = {0.5f, 1.0f, 0.8f};
  WriteDng(dir.File("balanced.dng"), known, spec);
  const cv::Mat image = ReadImage(dir.File("balanced.dng"));
  ASSERT_EQ(image.type(), CV_16UC3);
  std::vector<cv::Mat> written;
  std::vector<cv::Mat> read;
  cv::split(known, written);
  cv::split(image, read);
  // The multipliers pass through float rationals; 2 levels cover that and the rounding.
  constexpr double kGainTolLevels = 2.0;
  EXPECT_LE(MaxAbsDiff(read[2], written[2] * 2, 0), kGainTolLevels) << "red x 2";
  EXPECT_LE(MaxAbsDiff(read[1], written[1], 0), kGainTolLevels) << "green x 1";
  EXPECT_LE(MaxAbsDiff(read[0], written[0] * 1.25, 0), kGainTolLevels) << "blue x 1.25";
}

TEST(RawImage, MonochromeDngIsOneChannel) {
  TempDir dir;
  cv::Mat known;
  cv::extractChannel(KnownRamps(40, 56), known, 1);
  WriteDng(dir.File("mono.dng"), known,
           {DngLayout::kMonochrome, {}, 65535, ORIENTATION_TOPLEFT, false});
  const cv::Mat image = ReadImage(dir.File("mono.dng"));
  ASSERT_EQ(image.type(), CV_16UC1);
  EXPECT_LE(MaxAbsDiff(image, known, 0), kLinearRawTolLevels);
  EXPECT_LE(MaxAbsDiff(ReadImage(dir.File("mono.dng:gray")), known, 0), kLinearRawTolLevels);
}

TEST(RawImage, WhiteLevelMapsToFullScale) {
  // A 12-bit sensor: white level 4095. LibRaw scales by 65535 / 4095 (no auto-brightening, no
  // data-driven maximum), so the output is the written value x 16.0037, within a level.
  TempDir dir;
  cv::Mat known = KnownRamps(32, 48);
  known.convertTo(known, CV_16UC3, 4000.0 / 51000.0);
  DngSpec spec;
  spec.white_level = 4095;
  WriteDng(dir.File("twelve_bit.dng"), known, spec);
  const cv::Mat image = ReadImage(dir.File("twelve_bit.dng"));
  cv::Mat expected;
  known.convertTo(expected, CV_64FC3, 65535.0 / 4095.0);
  cv::Mat read;
  image.convertTo(read, CV_64FC3);
  EXPECT_LE(cv::norm(read, expected, cv::NORM_INF), 16.0 + kLinearRawTolLevels)
      << "one 12-bit step is 16 output levels";
}

TEST(RawImage, OrientationTagIsIgnored) {
  // The sensor grid is kept, as EXIF orientation is for JPEG: positions match the other images.
  TempDir dir;
  const cv::Mat known = KnownRamps(30, 44);
  DngSpec spec;
  spec.orientation = ORIENTATION_BOTRIGHT;  // "rotate 180"
  WriteDng(dir.File("rotated.dng"), known, spec);
  const cv::Mat image = ReadImage(dir.File("rotated.dng"));
  ASSERT_EQ(image.size(), known.size());
  EXPECT_LE(MaxAbsDiff(image, known, 0), kLinearRawTolLevels);
}

TEST(RawImage, DngIsRecognisedByContentUnderAnyName) {
  // A DNG named .tif must not be read as a plain TIFF by libtiff (which rejects LinearRaw).
  TempDir dir;
  const cv::Mat known = KnownRamps(24, 32);
  WriteDng(dir.File("disguised.tif"), known, {});
  const cv::Mat image = ReadImage(dir.File("disguised.tif"));
  ASSERT_EQ(image.type(), CV_16UC3);
  EXPECT_LE(MaxAbsDiff(image, known, 0), kLinearRawTolLevels);
}

TEST(RawImage, ReadImageIntoReusesTheBuffer) {
  TempDir dir;
  WriteDng(dir.File("a.dng"), KnownRamps(24, 32), {});
  const cv::Mat second = KnownRamps(24, 32) / 3;
  WriteDng(dir.File("b.dng"), second, {});
  cv::Mat buffer;
  ReadImageInto(dir.File("a.dng"), &buffer);
  const uchar* data = buffer.data;
  ReadImageInto(dir.File("b.dng"), &buffer);
  EXPECT_EQ(buffer.data, data);
  EXPECT_LE(MaxAbsDiff(buffer, second, 0), kLinearRawTolLevels);
  // Into a view of a larger image: the rows' stride is the parent's.
  cv::Mat canvas(40, 50, CV_16UC3, cv::Scalar::all(7));
  cv::Mat region = canvas(cv::Rect(10, 8, 32, 24));
  ReadImageInto(dir.File("b.dng"), &region);
  EXPECT_EQ(region.data, canvas.ptr(8) + 10 * 6);
  EXPECT_LE(MaxAbsDiff(canvas(cv::Rect(10, 8, 32, 24)), second, 0), kLinearRawTolLevels);
  EXPECT_EQ(canvas.at<cv::Vec3w>(0, 0), cv::Vec3w(7, 7, 7));
}

// ---------------------------------------------------------------------------------------------
// Bayer (CFA) DNG: demosaiced by LibRaw.

TEST(RawImage, BayerDngIsDemosaicedLinearly) {
  // Every interpolation AHD uses (Hamilton-Adams green, colour differences for red and blue) is
  // exact on a field linear in x and y, so away from the border (LibRaw interpolates the outer
  // pixels bilinearly from fewer neighbours) the demosaiced image is the known one; the
  // tolerance, 0.2 % of full scale, covers AHD's integer arithmetic and its direction choice.
  constexpr int kBorderPx = 4;
  constexpr double kDemosaicTolLevels = 0.002 * 65535;
  TempDir dir;
  const cv::Mat known = KnownRamps(48, 64);
  WriteDng(dir.File("bayer.dng"), known,
           {DngLayout::kBayer, {}, 65535, ORIENTATION_TOPLEFT, false});
  const cv::Mat image = ReadImage(dir.File("bayer.dng"));
  ASSERT_EQ(image.type(), CV_16UC3);
  ASSERT_EQ(image.size(), known.size());
  EXPECT_LE(MaxAbsDiff(image, known, kBorderPx), kDemosaicTolLevels);
  // The green plane is the selected channel, and it is a straight line down a column.
  const cv::Mat green = ReadImage(dir.File("bayer.dng:green"));
  cv::Mat green_of_all;
  cv::extractChannel(image, green_of_all, 1);
  EXPECT_EQ(cv::norm(green, green_of_all, cv::NORM_INF), 0.0);
  std::vector<double> rows;
  std::vector<double> values;
  for (int y = kBorderPx; y < green.rows - kBorderPx; ++y) {
    rows.push_back(y);
    values.push_back(green.at<uint16_t>(y, 31));
  }
  const LineFit fit = FitLine(rows, values);
  EXPECT_NEAR(fit.slope, 1000.0, 1000.0 * 0.002);
  EXPECT_LE(fit.max_residual, kDemosaicTolLevels);
}

// ---------------------------------------------------------------------------------------------
// Errors.

TEST(RawImageErrors, TruncatedDngNamesTheFile) {
  TempDir dir;
  for (const double fraction : {0.5, 0.9, 0.01}) {
    const std::string path = dir.File("cut.dng");
    WriteDng(path, KnownRamps(48, 64), {});
    fs::resize_file(path, static_cast<uintmax_t>(fs::file_size(path) * fraction));
    const std::string message = ErrorOf(path);
    EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << fraction << ": " << message;
  }
}

TEST(RawImageErrors, TruncatedPixelDataIsAnError) {
  // The IFD stays whole and the strips run past the end of the file: an error, not a silently
  // zero-filled image. (libtiff puts the IFD after the pixels unless it is checkpointed first.)
  TempDir dir;
  const std::string path = dir.File("short_pixels.dng");
  DngSpec spec;
  spec.ifd_first = true;
  WriteDng(path, KnownRamps(48, 64), spec);
  ASSERT_EQ(ReadImage(path).size(), cv::Size(64, 48));  // the file is good before the cut
  const std::string bytes = Slurp(path);
  constexpr size_t kPixelBytes = 64 * 48 * 3 * 2;
  ASSERT_GT(bytes.size(), kPixelBytes);
  uint32_t ifd_offset = 0;
  std::memcpy(&ifd_offset, bytes.data() + 4, 4);  // "II": little-endian, as this host
  ASSERT_LT(ifd_offset, bytes.size() - kPixelBytes) << "the IFD must precede the pixels";
  for (const double kept : {0.5, 0.99}) {
    Spit(path,
         bytes.substr(0, bytes.size() - kPixelBytes + static_cast<size_t>(kPixelBytes * kept)));
    const std::string message = ErrorOf(path);
    EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << kept << ": " << message;
    EXPECT_NE(message.find("end of file"), std::string::npos) << kept << ": " << message;
  }
}

TEST(RawImageErrors, NefThatIsNotRawNamesTheFile) {
  TempDir dir;
  // A PNG and a text file under a raw name: the extension sends them to LibRaw, which refuses.
  WriteImage(dir.File("photo.png"), cv::Mat(8, 8, CV_8UC3, cv::Scalar(10, 20, 30)));
  fs::copy_file(dir.File("photo.png"), dir.File("photo.nef"));
  Spit(dir.File("notes.NEF"), "this is not a camera raw file\n");
  for (const std::string name : {"photo.nef", "notes.NEF"}) {
    const std::string path = dir.File(name);
    const std::string message = ErrorOf(path + ":green");
    EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
    EXPECT_NE(message.find("LibRaw"), std::string::npos) << message;
  }
}

// ---------------------------------------------------------------------------------------------
// What a camera's JPEG does to G^2 (docs/detect.md, "Camera raw, JPEG and G²").
//
// One render (a packing of loaded grains, blur 1 px then Gaussian noise sigma 0.02, seed 17: the
// linear light a sensor sees) is saved through WriteImage in several ways and measured with
// MeasureG2's defaults (noise correction with sigma estimated from each image, as `fringe detect`
// does) at the true grain positions. Each variant's G^2 is divided by that of the 16-bit linear
// TIFF, grain by grain, over the loaded grains.

constexpr double kCameraGamma = 1.0 / 2.2;  // the sRGB-like encoding of a camera's JPEG
constexpr int kJpegQuality = 95;            // WriteImage's JPEG quality

// 30 grains at the rig's 9.4 px/mm (radii 60 and 75 px) on 840 x 640 px, compressed to the
// default 100 N/m (seed 5).
const Scene& JpegScene() {
  static const Scene scene = [] {
    PackingOptions o;
    o.grains = 30;
    o.width_px = 840;
    o.height_px = 640;
    o.px_per_mm = 9.4;
    o.seed = 5;
    Scene s = MakePacking(o).scene;
    s.white.reset();
    s.uv.reset();
    s.polarized->bit_depth = 32;  // float: every variant is made from the same linear light
    Effect blur;
    blur.type = EffectType::kBlur;
    blur.sigma_px = 1.0;
    Effect noise;
    noise.type = EffectType::kGaussianNoise;
    noise.sigma = 0.02;
    noise.seed = 17;
    s.effects = {blur, noise};
    return s;
  }();
  return scene;
}

struct RatioStats {
  double median = 0.0;
  double p10 = 0.0;  // 10th percentile
  double p90 = 0.0;  // 90th percentile
  double min = 0.0;
  double max = 0.0;
  int grains = 0;
};

double Percentile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  const double at = q * static_cast<double>(values.size() - 1);
  const size_t i = static_cast<size_t>(at);
  const double frac = at - static_cast<double>(i);
  return i + 1 < values.size() ? values[i] * (1 - frac) + values[i + 1] * frac : values[i];
}

// G^2 of `variant` over G^2 of `reference`, over the scene's loaded grains.
RatioStats Ratios(const std::vector<GrainG2>& variant,
                  const std::vector<GrainG2>& reference,
                  const Scene& scene) {
  std::vector<double> ratios;
  for (size_t i = 0; i < scene.grains.size(); ++i) {
    if (!scene.grains[i].Loaded() || !reference[i].mean || *reference[i].mean <= 0) continue;
    ratios.push_back(*variant[i].mean / *reference[i].mean);
  }
  RatioStats stats;
  stats.grains = static_cast<int>(ratios.size());
  if (ratios.empty()) return stats;
  stats.median = Percentile(ratios, 0.5);
  stats.p10 = Percentile(ratios, 0.1);
  stats.p90 = Percentile(ratios, 0.9);
  stats.min = *std::min_element(ratios.begin(), ratios.end());
  stats.max = *std::max_element(ratios.begin(), ratios.end());
  return stats;
}

TEST(JpegG2Bias, GammaAndCompressionOfACameraJpeg) {
  const Scene& scene = JpegScene();
  RenderOptions render;
  render.white = false;
  render.uv = false;
  const cv::Mat light = RenderScene(scene, render).polarized;  // CV_32FC1 in [0, 1]
  ASSERT_EQ(light.type(), CV_32FC1);
  Scene noiseless_scene = scene;
  noiseless_scene.effects.resize(1);  // the blur only
  const cv::Mat noiseless = RenderScene(noiseless_scene, render).polarized;
  std::vector<GrainCircle> circles;
  for (const Grain& g : scene.grains) circles.push_back({g.x_px, g.y_px, g.radius_px});
  cv::Mat encoded;  // light^(1/2.2), as a camera stores it
  cv::pow(light, kCameraGamma, encoded);

  TempDir dir;
  const auto save_and_measure = [&](const std::string& name, const cv::Mat& unit, int depth) {
    cv::Mat stored;
    unit.convertTo(stored, depth, depth == CV_8U ? 255.0 : 65535.0);
    WriteImage(dir.File(name), stored);
    return MeasureG2(ReadImage(dir.File(name)), circles, G2Options(), nullptr);
  };
  const std::vector<GrainG2> tiff = save_and_measure("linear16.tif", light, CV_16U);
  const std::vector<GrainG2> gamma_tiff = save_and_measure("gamma16.tif", encoded, CV_16U);
  const std::vector<GrainG2> png8 = save_and_measure("linear8.png", light, CV_8U);
  const std::vector<GrainG2> jpeg_linear = save_and_measure("linear.jpg", light, CV_8U);
  const std::vector<GrainG2> jpeg_camera = save_and_measure("camera.jpg", encoded, CV_8U);
  // The camera JPEG decoded back to linear light (I^2.2) before measuring.
  cv::Mat relinearised = ToUnitFloat(ReadImage(dir.File("camera.jpg")));
  cv::pow(relinearised, 1.0 / kCameraGamma, relinearised);
  const std::vector<GrainG2> jpeg_relinearised =
      MeasureG2(relinearised, circles, G2Options(), nullptr);
  // The gamma's effect on the light itself, without noise (and so without noise correction).
  G2Options no_correction;
  no_correction.noise_correction = false;
  cv::Mat noiseless_encoded;
  cv::pow(noiseless, kCameraGamma, noiseless_encoded);
  const std::vector<GrainG2> noiseless_linear =
      MeasureG2(noiseless, circles, no_correction, nullptr);
  const std::vector<GrainG2> noiseless_gamma =
      MeasureG2(noiseless_encoded, circles, no_correction, nullptr);

  struct Row {
    const char* name;
    RatioStats stats;
  };
  const Row rows[] = {
      {"gamma 1/2.2 alone, noiseless", Ratios(noiseless_gamma, noiseless_linear, scene)},
      {"gamma 1/2.2 alone (16-bit TIFF)", Ratios(gamma_tiff, tiff, scene)},
      {"8-bit quantisation alone (PNG)", Ratios(png8, tiff, scene)},
      {"compression alone (linear 8-bit JPEG q95)", Ratios(jpeg_linear, tiff, scene)},
      {"camera JPEG (gamma 1/2.2 + 8-bit JPEG q95)", Ratios(jpeg_camera, tiff, scene)},
      {"camera JPEG re-linearised (I^2.2)", Ratios(jpeg_relinearised, tiff, scene)},
  };
  for (const Row& row : rows) {
    std::printf("%-44s over %d loaded grains: median %.3f, 10-90%% %.3f-%.3f, %.3f-%.3f\n",
                row.name, row.stats.grains, row.stats.median, row.stats.p10, row.stats.p90,
                row.stats.min, row.stats.max);
  }
  const RatioStats& gamma_noiseless = rows[0].stats;
  const RatioStats& gamma_noisy = rows[1].stats;
  const RatioStats& quantised = rows[2].stats;
  const RatioStats& compressed = rows[3].stats;
  const RatioStats& camera = rows[4].stats;
  const RatioStats& relinearised_stats = rows[5].stats;
  ASSERT_GE(gamma_noiseless.grains, 25);  // the packing's force-bearing grains

  // Gamma, noiseless: by the chain rule each pixel's G^2 is multiplied by (g I^(g-1))^2, which
  // is >= g^2 = 0.207 for I <= 1 and < 1 where I > g^(1/(1-g)) = 0.236: fringes live mostly in
  // the bright part, so the median falls (measured 0.62), and no grain falls below g^2.
  EXPECT_LT(gamma_noiseless.median, 0.8) << "gamma lowers G^2 of loaded grains by > 20 %";
  EXPECT_GE(gamma_noiseless.min, kCameraGamma * kCameraGamma);
  // With the noise: gamma multiplies the noise too, by g I^(g-1) (1.6 x at I = 0.1), so it is
  // no longer signal-independent and the noise correction cannot remove it; dim grains (mean
  // G^2 ~1e-3 /px^2, where 0.75 sigma^2 = 3e-4 is already a third) read several times too high.
  EXPECT_GT(gamma_noisy.max, 2.0) << "dim grains' G^2 at least doubles";
  // 8-bit quantisation: its noise, 1/(255 sqrt 12) = 1.1e-3, is white and small beside
  // sigma = 0.02, and the noise estimate includes it: below 0.5 % on the median.
  EXPECT_NEAR(quantised.median, 1.0, 0.005);
  // JPEG q95 alone: the DCT quantisation drops fine detail (noise and the sharpest fringes), so
  // G^2 can only lose; measured -0.7 % median, a few % on dim grains.
  EXPECT_LT(compressed.median, 1.0);
  EXPECT_GT(compressed.median, 0.97);
  EXPECT_LE(compressed.p90, 1.0);
  // The camera JPEG is dominated by its gamma; undoing the gamma recovers the linear G^2 to
  // within a few % (measured +0.9 % median).
  EXPECT_LT(camera.median, 0.8);
  EXPECT_NEAR(relinearised_stats.median, 1.0, 0.03);
}

}  // namespace
}  // namespace fringe
