// TIFF through libtiff: 8/16-bit gray and RGB and 32-bit float gray, read from strips or tiles,
// contiguous or separate planes, min-is-black or min-is-white (inverted), extra samples dropped,
// first page only; written uncompressed in strips of about 1 MiB, BigTIFF when the pixels need
// it. A TIFF that is a DNG goes on to the camera raw codec. libtiff's messages are captured per
// thread and put into the exception instead of printed.
#include <tiffio.h>

#include <algorithm>
#include <cassert>
#include <climits>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "imaging/codecs/codec.h"
#include "util/atomic_file.h"

namespace fringe {
namespace codecs {
namespace {

constexpr const char* kTiffDepths = "(supported: 8, 16, 32-bit float)";

// Strips of about 1 MiB: few enough for fast sequential reads, small enough for readers that
// buffer one strip.
constexpr size_t kTargetStripBytes = size_t{1} << 20;
// Above this many pixel bytes a classic TIFF's 32-bit offsets may overflow: write BigTIFF.
constexpr uint64_t kBigTiffThresholdBytes = uint64_t{3} << 30;
// The TIFF reader's caps besides the pixel cap, checked before anything is allocated (a
// compressed file, or its tiles, can claim any size in a few bytes): an image's decoded samples
// at most 8 bytes a pixel under the pixel cap (four 16-bit samples), and a tile at most 2^29
// bytes (512 MiB) and at most what that allows an image.
constexpr uint64_t kMaxTiffBytesPerPixel = 8;
constexpr uint64_t kMaxTiffDecodedBytes = uint64_t{1} << 29;

// DNG's LinearRaw photometric interpretation (DNG 1.4 spec; libtiff defines no name for it).
constexpr uint16_t kPhotometricLinearRaw = 34892;

// True when the open TIFF is a DNG: its first IFD has the DNGVersion tag, or its photometric
// interpretation is CFA or LinearRaw (raw sensor data that only a raw decoder can render).
bool IsDngTiff(TIFF* tif) {
  uint8_t* version = nullptr;
  if (TIFFGetField(tif, TIFFTAG_DNGVERSION, &version) && version != nullptr) return true;
  uint16_t photometric = 0;
  return TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric) &&
         (photometric == PHOTOMETRIC_CFA || photometric == kPhotometricLinearRaw);
}

// ---------------------------------------------------------------------------------------------
// libtiff diagnostics: captured per thread instead of printed, and put into the exception.

thread_local std::string tiff_errors;
thread_local std::string tiff_warnings;

void AppendMessage(std::string* log, const char* module, const char* format, va_list args) {
  constexpr size_t kMaxLogChars = 2000;
  if (log->size() > kMaxLogChars) return;
  char text[1024];
  std::vsnprintf(text, sizeof(text), format, args);
  if (!log->empty()) *log += "; ";
  if (module != nullptr && *module != '\0') {
    *log += module;
    *log += ": ";
  }
  *log += text;
}

void TiffErrorHandler(const char* module, const char* format, va_list args) {
  AppendMessage(&tiff_errors, module, format, args);
}

void TiffWarningHandler(const char* module, const char* format, va_list args) {
  AppendMessage(&tiff_warnings, module, format, args);
}

// Installs the capturing handlers and clears this thread's messages. The handlers are global and
// OpenCV's TIFF codec installs its own the first time it is used, so this runs before every
// libtiff call sequence rather than once.
void BeginTiffCall() {
  TIFFSetErrorHandler(TiffErrorHandler);
  TIFFSetWarningHandler(TiffWarningHandler);
  tiff_errors.clear();
  tiff_warnings.clear();
}

// What libtiff said since BeginTiffCall(), without the "<path>: " libtiff puts before some of its
// messages (the exception message starts with the path already).
std::string TiffMessage(const std::string& path) {
  std::string message = !tiff_errors.empty()     ? tiff_errors
                        : !tiff_warnings.empty() ? tiff_warnings
                                                 : "libtiff gave no details";
  const std::string prefix = path + ": ";
  for (size_t at = message.find(prefix); at != std::string::npos; at = message.find(prefix, at)) {
    message.erase(at, prefix.size());
  }
  return message;
}

struct TiffCloser {
  void operator()(TIFF* tif) const { TIFFClose(tif); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffCloser>;

// ---------------------------------------------------------------------------------------------
// Sample shuffling shared by the TIFF reader and writer.

// Copies `pixels` pixels of `src_samples` samples each into `dst` (`dst_channels` samples per
// pixel): sample s of a source pixel goes to channel channel_of_sample[s], or is dropped when
// that is negative.
template <int kBytes>
void ScatterRow(const uint8_t* src,
                int src_samples,
                const int* channel_of_sample,
                int pixels,
                uint8_t* dst,
                int dst_channels) {
  for (int x = 0; x < pixels; ++x) {
    const uint8_t* in = src + static_cast<size_t>(x) * src_samples * kBytes;
    uint8_t* px = dst + static_cast<size_t>(x) * dst_channels * kBytes;
    for (int s = 0; s < src_samples; ++s) {
      const int c = channel_of_sample[s];
      if (c >= 0) std::memcpy(px + c * kBytes, in + s * kBytes, kBytes);
    }
  }
}

void ScatterRow(int bytes_per_sample,
                const uint8_t* src,
                int src_samples,
                const int* channel_of_sample,
                int pixels,
                uint8_t* dst,
                int dst_channels) {
  switch (bytes_per_sample) {
    case 1:
      return ScatterRow<1>(src, src_samples, channel_of_sample, pixels, dst, dst_channels);
    case 2:
      return ScatterRow<2>(src, src_samples, channel_of_sample, pixels, dst, dst_channels);
    case 4:
      return ScatterRow<4>(src, src_samples, channel_of_sample, pixels, dst, dst_channels);
  }
  assert(false && "bytes per sample must be 1, 2 or 4");
}

// Swaps the first and third channel of every pixel of a 3-channel image, in place (RGB <-> BGR).
template <typename T>
void SwapRedBlue(cv::Mat* image) {
  for (int r = 0; r < image->rows; ++r) {
    T* p = image->ptr<T>(r);
    for (int x = 0; x < image->cols; ++x) std::swap(p[3 * x], p[3 * x + 2]);
  }
}

// ---------------------------------------------------------------------------------------------
// TIFF reading.

// How a TIFF's samples map onto the cv::Mat it is read into.
struct TiffLayout {
  int width = 0;
  int height = 0;
  int samples_per_pixel = 1;
  int bytes_per_sample = 1;
  int depth = CV_8U;  // of the Mat
  int channels = 1;   // of the Mat: 1 or 3
  bool separate_planes = false;
  bool min_is_white = false;
  bool compressed = false;
  std::vector<int> channel_of_sample;  // Mat channel of each file sample, -1 when dropped
};

std::string PhotometricName(uint16_t photometric) {
  switch (photometric) {
    case PHOTOMETRIC_PALETTE:
      return "palette (colour-mapped)";
    case PHOTOMETRIC_MASK:
      return "transparency mask";
    case PHOTOMETRIC_SEPARATED:
      return "separated (CMYK)";
    case PHOTOMETRIC_YCBCR:
      return "YCbCr";
    case PHOTOMETRIC_CIELAB:
    case PHOTOMETRIC_ICCLAB:
    case PHOTOMETRIC_ITULAB:
      return "L*a*b*";
    case PHOTOMETRIC_LOGL:
    case PHOTOMETRIC_LOGLUV:
      return "LogL/LogLuv";
  }
  return std::to_string(photometric);
}

// The open TIFF's image size, refusing one that is missing, zero, over the pixel cap or too large
// for a cv::Mat.
void ReadTiffSize(TIFF* tif, const std::string& path, uint32_t* width, uint32_t* height) {
  if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, width) ||
      !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, height) || *width == 0 || *height == 0) {
    Fail(path, "truncated or corrupt TIFF: missing or zero image size");
  }
  CheckPixelCap(path, *width, *height);
  if (*width > INT_MAX || *height > INT_MAX) {
    Fail(path, "unsupported TIFF: " + std::to_string(*width) + " x " + std::to_string(*height) +
                   " pixels is too large");
  }
}

TiffLayout ReadTiffLayout(TIFF* tif, const std::string& path) {
  const std::string corrupt = "truncated or corrupt TIFF: ";
  const std::string unsupported = "unsupported TIFF: ";
  uint32_t width = 0;
  uint32_t height = 0;
  ReadTiffSize(tif, path, &width, &height);  // before the layout is checked or anything allocated
  uint16_t bits = 1;
  uint16_t samples = 1;
  uint16_t format = SAMPLEFORMAT_UINT;
  uint16_t planar = PLANARCONFIG_CONTIG;
  uint16_t compression = COMPRESSION_NONE;
  uint16_t photometric = 0;
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &samples);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &format);
  TIFFGetFieldDefaulted(tif, TIFFTAG_PLANARCONFIG, &planar);
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
  if (!TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric)) {
    photometric = samples >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK;
  }

  TiffLayout layout;
  layout.width = static_cast<int>(width);
  layout.height = static_cast<int>(height);
  layout.samples_per_pixel = samples;
  layout.bytes_per_sample = bits / 8;
  layout.separate_planes = planar == PLANARCONFIG_SEPARATE;
  layout.compressed = compression != COMPRESSION_NONE;
  if (samples == 0) Fail(path, corrupt + "0 samples per pixel");
  // The pixel count is under the pixel cap (CheckPixelCap above); the samples per pixel are not.
  const uint64_t pixels = uint64_t{width} * height;
  const uint64_t decoded_bytes = pixels * samples * std::max(1, bits / 8);
  const uint64_t max_bytes = MaxImagePixels() * kMaxTiffBytesPerPixel;
  if (decoded_bytes > max_bytes) {
    Fail(path, unsupported + std::to_string(decoded_bytes) + " bytes of samples (" +
                   std::to_string(samples) + " per pixel) is above the reader's cap of " +
                   std::to_string(max_bytes) + " bytes (" + std::to_string(kMaxTiffBytesPerPixel) +
                   " a pixel under the pixel cap)");
  }
  if (planar != PLANARCONFIG_CONTIG && planar != PLANARCONFIG_SEPARATE) {
    Fail(path, corrupt + "planar configuration " + std::to_string(planar));
  }

  if (bits != 8 && bits != 16 && bits != 32) {
    Fail(path, unsupported + std::to_string(bits) + " bits per sample " + kTiffDepths);
  }
  if (format == SAMPLEFORMAT_IEEEFP) {
    if (bits != 32) {
      Fail(path, unsupported + std::to_string(bits) + "-bit floating-point samples " + kTiffDepths);
    }
    layout.depth = CV_32F;
  } else if (format == SAMPLEFORMAT_UINT || format == SAMPLEFORMAT_VOID) {
    if (bits == 32) Fail(path, unsupported + "32-bit integer samples " + kTiffDepths);
    layout.depth = bits == 8 ? CV_8U : CV_16U;
  } else if (format == SAMPLEFORMAT_INT) {
    Fail(path, unsupported + "signed integer samples " + kTiffDepths);
  } else {
    Fail(path, unsupported + "sample format " + std::to_string(format) + " " + kTiffDepths);
  }

  layout.channel_of_sample.assign(samples, -1);  // extra samples (alpha, ...) are dropped
  switch (photometric) {
    case PHOTOMETRIC_MINISWHITE:
      layout.min_is_white = true;
      [[fallthrough]];
    case PHOTOMETRIC_MINISBLACK:
      layout.channels = 1;
      layout.channel_of_sample[0] = 0;
      break;
    case PHOTOMETRIC_RGB:
      if (samples < 3) {
        Fail(path, corrupt + "RGB with " + std::to_string(samples) + " samples per pixel");
      }
      layout.channels = 3;
      layout.channel_of_sample[0] = 2;  // file RGB -> BGR in memory
      layout.channel_of_sample[1] = 1;
      layout.channel_of_sample[2] = 0;
      break;
    default:
      Fail(path, unsupported + "photometric interpretation " + PhotometricName(photometric) +
                     " (supported: min-is-black, min-is-white, RGB)");
  }
  if (layout.depth == CV_32F && layout.channels != 1) {
    Fail(path, unsupported + "32-bit float colour (float is supported for grayscale only)");
  }
  if (layout.depth == CV_32F && layout.min_is_white) {
    Fail(path, unsupported + "min-is-white with 32-bit float samples");
  }
  if (!TIFFIsCODECConfigured(compression)) {
    Fail(path, unsupported + "compression scheme " + std::to_string(compression) +
                   " is not available in this libtiff build");
  }
  return layout;
}

void ReadTiffStrips(TIFF* tif, const std::string& path, const TiffLayout& l, cv::Mat* out) {
  const uint32_t height = static_cast<uint32_t>(l.height);
  uint32_t rows_per_strip = 0;
  TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rows_per_strip);
  if (rows_per_strip == 0 || rows_per_strip > height) rows_per_strip = height;
  const tmsize_t row_bytes = static_cast<tmsize_t>(l.width) * l.channels * l.bytes_per_sample;

  // Fast path: the file's rows are the Mat's rows, so libtiff decodes straight into the buffer.
  if (!l.separate_planes && l.samples_per_pixel == l.channels && out->isContinuous() &&
      TIFFScanlineSize(tif) == row_bytes) {
    for (uint32_t row = 0; row < height; row += rows_per_strip) {
      const uint32_t strip = TIFFComputeStrip(tif, row, 0);
      const tmsize_t want =
          static_cast<tmsize_t>(std::min(rows_per_strip, height - row)) * row_bytes;
      if (TIFFReadEncodedStrip(tif, strip, out->ptr(static_cast<int>(row)), want) != want) {
        Fail(path, "truncated or corrupt TIFF: cannot read strip " + std::to_string(strip) + ": " +
                       TiffMessage(path));
      }
    }
    if (l.channels == 3) {
      if (l.depth == CV_8U) SwapRedBlue<uint8_t>(out);
      if (l.depth == CV_16U) SwapRedBlue<uint16_t>(out);
    }
    return;
  }

  // General path: one row at a time through a row buffer, shuffling samples into place.
  std::vector<uint8_t> line(static_cast<size_t>(TIFFScanlineSize(tif)));
  const int planes = l.separate_planes ? l.samples_per_pixel : 1;
  const int samples_in_line = l.separate_planes ? 1 : l.samples_per_pixel;
  for (int plane = 0; plane < planes; ++plane) {
    const int* channel_of_sample = &l.channel_of_sample[l.separate_planes ? plane : 0];
    if (l.separate_planes && *channel_of_sample < 0) continue;  // a dropped plane
    for (uint32_t row = 0; row < height; ++row) {
      if (TIFFReadScanline(tif, line.data(), row, static_cast<uint16_t>(plane)) < 0) {
        Fail(path, "truncated or corrupt TIFF: cannot read row " + std::to_string(row) + ": " +
                       TiffMessage(path));
      }
      ScatterRow(l.bytes_per_sample, line.data(), samples_in_line, channel_of_sample, l.width,
                 out->ptr(static_cast<int>(row)), l.channels);
    }
  }
}

void ReadTiffTiles(TIFF* tif, const std::string& path, const TiffLayout& l, cv::Mat* out) {
  uint32_t tile_width = 0;
  uint32_t tile_height = 0;
  TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tile_width);
  TIFFGetField(tif, TIFFTAG_TILELENGTH, &tile_height);
  const int samples_in_tile = l.separate_planes ? 1 : l.samples_per_pixel;
  const tmsize_t tile_bytes = TIFFTileSize(tif);
  const size_t tile_row_bytes =
      static_cast<size_t>(tile_width) * samples_in_tile * l.bytes_per_sample;
  if (tile_width == 0 || tile_height == 0 || tile_bytes <= 0 ||
      static_cast<size_t>(tile_bytes) != tile_row_bytes * tile_height) {
    Fail(path, "truncated or corrupt TIFF: bad tile size " + std::to_string(tile_width) + " x " +
                   std::to_string(tile_height));
  }
  // The tile buffer is allocated before a byte is decoded, and a tile may be far larger than the
  // image (fuzz/regressions.md: 134217744 x 16 tiles for a 20 x 18 image asked for 2 GiB). A tile
  // is never allowed more bytes than the largest image the pixel cap admits, so lowering
  // FRINGE_MAX_PIXELS bounds every allocation of the reader.
  const uint64_t max_tile_bytes =
      std::min(kMaxTiffDecodedBytes, MaxImagePixels() * kMaxTiffBytesPerPixel);
  if (static_cast<uint64_t>(tile_bytes) > max_tile_bytes) {
    Fail(path, "unsupported TIFF: tiles of " + std::to_string(tile_width) + " x " +
                   std::to_string(tile_height) + " pixels (" + std::to_string(tile_bytes) +
                   " bytes) are above the reader's cap of " + std::to_string(max_tile_bytes) +
                   " bytes");
  }
  std::vector<uint8_t> tile(static_cast<size_t>(tile_bytes));
  const int planes = l.separate_planes ? l.samples_per_pixel : 1;
  const size_t pixel_bytes = static_cast<size_t>(l.channels) * l.bytes_per_sample;
  for (int plane = 0; plane < planes; ++plane) {
    const int* channel_of_sample = &l.channel_of_sample[l.separate_planes ? plane : 0];
    if (l.separate_planes && *channel_of_sample < 0) continue;
    for (uint32_t y0 = 0; y0 < static_cast<uint32_t>(l.height); y0 += tile_height) {
      for (uint32_t x0 = 0; x0 < static_cast<uint32_t>(l.width); x0 += tile_width) {
        const uint32_t index = TIFFComputeTile(tif, x0, y0, 0, static_cast<uint16_t>(plane));
        if (TIFFReadEncodedTile(tif, index, tile.data(), tile_bytes) != tile_bytes) {
          Fail(path, "truncated or corrupt TIFF: cannot read tile " + std::to_string(index) + ": " +
                         TiffMessage(path));
        }
        const int rows = static_cast<int>(std::min(tile_height, l.height - y0));
        const int cols = static_cast<int>(std::min(tile_width, l.width - x0));
        for (int r = 0; r < rows; ++r) {
          ScatterRow(l.bytes_per_sample, tile.data() + r * tile_row_bytes, samples_in_tile,
                     channel_of_sample, cols, out->ptr(static_cast<int>(y0) + r) + x0 * pixel_bytes,
                     l.channels);
        }
      }
    }
  }
}

void ReadTiffInto(const EncodedFile& file, cv::Mat* out) {
  const std::string& path = file.path;
  BeginTiffCall();
  TiffPtr tif(TIFFOpen(path.c_str(), "r"));
  if (!tif) Fail(path, "truncated or corrupt TIFF: " + TiffMessage(path));
  if (IsDngTiff(tif.get())) {
    tif.reset();
    CameraRawCodec().Decode(file, out);
    return;
  }
  const TiffLayout layout = ReadTiffLayout(tif.get(), path);
  const uint64_t pixel_bytes = static_cast<uint64_t>(layout.width) * layout.height *
                               layout.samples_per_pixel * layout.bytes_per_sample;
  if (!layout.compressed && pixel_bytes > file.bytes) {
    Fail(path, "truncated or corrupt TIFF: " + std::to_string(pixel_bytes) +
                   " bytes of uncompressed pixels do not fit in a file of " +
                   std::to_string(file.bytes) + " bytes");
  }
  AllocateImage(path, layout.height, layout.width, CV_MAKETYPE(layout.depth, layout.channels), out);
  if (TIFFIsTiled(tif.get())) {
    ReadTiffTiles(tif.get(), path, layout, out);
  } else {
    ReadTiffStrips(tif.get(), path, layout, out);
  }
  if (layout.min_is_white) cv::bitwise_not(*out, *out);
}

// ---------------------------------------------------------------------------------------------
// TIFF writing.

// Writes `image` (CV_8UC1, CV_16UC1, CV_32FC1, CV_8UC3 or CV_16UC3) to `path` atomically:
// uncompressed, contiguous, top-left, RGB order for colour.
void WriteTiff(const std::string& path, const cv::Mat& image) {
  const int channels = image.channels();
  const int bytes_per_sample = static_cast<int>(image.elemSize1());
  const size_t row_bytes = static_cast<size_t>(image.cols) * image.elemSize();
  const uint32_t rows = static_cast<uint32_t>(image.rows);
  const uint32_t rows_per_strip = static_cast<uint32_t>(
      std::clamp<size_t>(kTargetStripBytes / row_bytes, 1, static_cast<size_t>(rows)));
  const bool big_tiff = static_cast<uint64_t>(rows) * row_bytes > kBigTiffThresholdBytes;
  WriteAtomically(path, [&](const std::string& temporary_path) {
    BeginTiffCall();
    TiffPtr tif(TIFFOpen(temporary_path.c_str(), big_tiff ? "w8" : "w"));
    if (!tif) Fail(path, "cannot write TIFF: " + TiffMessage(temporary_path));
    TIFF* t = tif.get();
    const bool fields_ok =
        TIFFSetField(t, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(image.cols)) &&
        TIFFSetField(t, TIFFTAG_IMAGELENGTH, rows) &&
        TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, 8 * bytes_per_sample) &&
        TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, channels) &&
        TIFFSetField(t, TIFFTAG_SAMPLEFORMAT,
                     image.depth() == CV_32F ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT) &&
        TIFFSetField(t, TIFFTAG_PHOTOMETRIC,
                     channels == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK) &&
        TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) &&
        TIFFSetField(t, TIFFTAG_COMPRESSION, COMPRESSION_NONE) &&
        TIFFSetField(t, TIFFTAG_ORIENTATION, ORIENTATION_TOPLEFT) &&
        TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, rows_per_strip);
    if (!fields_ok) Fail(path, "cannot write TIFF: " + TiffMessage(temporary_path));
    static const int kBgrToRgb[3] = {2, 1, 0};
    std::vector<uint8_t> strip(rows_per_strip * row_bytes);
    for (uint32_t row = 0; row < rows; row += rows_per_strip) {
      const uint32_t strip_rows = std::min(rows_per_strip, rows - row);
      for (uint32_t r = 0; r < strip_rows; ++r) {
        const uint8_t* src = image.ptr(static_cast<int>(row + r));
        uint8_t* dst = strip.data() + r * row_bytes;
        if (channels == 3) {
          ScatterRow(bytes_per_sample, src, 3, kBgrToRgb, image.cols, dst, 3);
        } else {
          std::memcpy(dst, src, row_bytes);
        }
      }
      const tmsize_t strip_bytes = static_cast<tmsize_t>(strip_rows * row_bytes);
      if (TIFFWriteEncodedStrip(t, row / rows_per_strip, strip.data(), strip_bytes) !=
          strip_bytes) {
        Fail(path, "cannot write TIFF: " + TiffMessage(temporary_path));
      }
    }
    if (!TIFFWriteDirectory(t)) Fail(path, "cannot write TIFF: " + TiffMessage(temporary_path));
    tif.reset();  // close before WriteAtomically renames the file
  });
}

class TiffImageCodec final : public ImageCodec {
 public:
  const char* Name() const override { return "TIFF"; }
  bool Recognizes(const EncodedFile& file) const override;
  void ReadHeader(const EncodedFile& file, ImageHeader* header) const override;
  void Decode(const EncodedFile& file, cv::Mat* out) const override { ReadTiffInto(file, out); }
  std::vector<std::string> WriteExtensions() const override { return {".tif", ".tiff"}; }
  std::vector<int> WritableTypes() const override {
    return {CV_8UC1, CV_16UC1, CV_32FC1, CV_8UC3, CV_16UC3};
  }
  void Encode(const std::string& path,
              const std::string& /*ext*/,
              const cv::Mat& image) const override {
    WriteTiff(path, image);
  }
};

// Classic TIFF ("II*", "MM*") and BigTIFF ("II+", "MM+"), either byte order.
bool TiffImageCodec::Recognizes(const EncodedFile& file) const {
  return file.StartsWith("II*\0", 4) || file.StartsWith("MM\0*", 4) ||
         file.StartsWith("II+\0", 4) || file.StartsWith("MM\0+", 4);
}

void TiffImageCodec::ReadHeader(const EncodedFile& file, ImageHeader* header) const {
  BeginTiffCall();
  TiffPtr tif(TIFFOpen(file.path.c_str(), "r"));
  if (!tif) Fail(file.path, "truncated or corrupt TIFF: " + TiffMessage(file.path));
  uint32_t width = 0;
  uint32_t height = 0;
  ReadTiffSize(tif.get(), file.path, &width, &height);
  header->width = static_cast<int>(width);
  header->height = static_cast<int>(height);
}

}  // namespace

const ImageCodec& TiffCodec() {
  static const TiffImageCodec codec;
  return codec;
}

}  // namespace codecs
}  // namespace fringe
