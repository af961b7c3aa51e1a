// BMP: the headers checked the way OpenCV's decoder reads them (it throws, and prints on stderr,
// when a read runs past the end of the file), and the pixel data checked to be all there (for
// RLE, walked code by code as OpenCV's decoder walks it); the pixels then decoded by OpenCV.
// Written by OpenCV's encoder.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <initializer_list>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "imaging/codecs/codec.h"
#include "imaging/codecs/opencv_codec.h"

namespace fringe {
namespace codecs {
namespace {

// BMP compression codes (the DIB header's biCompression).
constexpr uint32_t kBmpRgb = 0;  // uncompressed
constexpr uint32_t kBmpRle8 = 1;
constexpr uint32_t kBmpRle4 = 2;
constexpr uint32_t kBmpBitfields = 3;  // uncompressed, channels given by bit masks

// A BMP as OpenCV will read it: the file header (14 bytes), then a DIB header of 12 bytes (OS/2
// BITMAPCOREHEADER) or of 36 bytes and more (BITMAPINFOHEADER, 40, and its later extensions),
// then the palette or bit masks, then the pixel rows from bfOffBits.
struct BmpLayout {
  uint64_t pixel_offset = 0;       // bfOffBits: where the pixel data starts
  int64_t width = 0;               // px, at least 1
  int64_t height = 0;              // px, at least 1 (a top-down BMP stores it negated)
  int bits = 0;                    // per pixel
  uint32_t compression = kBmpRgb;  // one of the four above
};

uint32_t LittleEndian(const std::string& bytes, size_t at, int n) {
  uint32_t value = 0;
  for (int i = n - 1; i >= 0; --i) {
    value = (value << 8) | static_cast<unsigned char>(bytes[at + static_cast<size_t>(i)]);
  }
  return value;
}

std::string BmpCompressionName(uint32_t compression) {
  switch (compression) {
    case kBmpRgb:
      return "none";
    case kBmpRle8:
      return "RLE8";
    case kBmpRle4:
      return "RLE4";
    case kBmpBitfields:
      return "bit fields";
    case 4:
      return "JPEG";
    case 5:
      return "PNG";
    case 6:
      return "alpha bit fields";
    case 11:
    case 12:
    case 13:
      return "CMYK";
  }
  return std::to_string(compression);
}

// Reads and checks a BMP's headers (`bytes` is the whole file): refuses a DIB header, size, bit
// count or compression that OpenCV cannot decode, by name; an image over the pixel cap; and a
// file that ends before the headers, palette and bit masks OpenCV reads.
BmpLayout ReadBmpHeader(const std::string& path, const std::string& bytes, ImageHeader* header) {
  const uint64_t n = bytes.size();
  const auto truncated = [&](uint64_t needed) {
    Fail(path, "truncated BMP: " + std::to_string(n) + " bytes, its header needs " +
                   std::to_string(needed));
  };
  if (n < 18) truncated(18);  // the file header and the DIB header's size
  BmpLayout l;
  l.pixel_offset = LittleEndian(bytes, 10, 4);
  const uint64_t dib_bytes = LittleEndian(bytes, 14, 4);
  const bool core = dib_bytes == 12;
  if (!core && (dib_bytes < 36 || dib_bytes > INT32_MAX)) {
    Fail(path, "corrupt BMP: a DIB header of " + std::to_string(dib_bytes) +
                   " bytes (12 for OS/2, 40 or more for Windows bitmaps)");
  }
  if (n < 14 + dib_bytes) truncated(14 + dib_bytes);
  uint32_t planes = 0;
  uint64_t colours_used = 0;
  int64_t height = 0;
  if (core) {
    l.width = LittleEndian(bytes, 18, 2);
    height = LittleEndian(bytes, 20, 2);
    planes = LittleEndian(bytes, 22, 2);
    l.bits = static_cast<int>(LittleEndian(bytes, 24, 2));
  } else {
    l.width = static_cast<int32_t>(LittleEndian(bytes, 18, 4));
    height = static_cast<int32_t>(LittleEndian(bytes, 22, 4));
    planes = LittleEndian(bytes, 26, 2);
    l.bits = static_cast<int>(LittleEndian(bytes, 28, 2));
    l.compression = LittleEndian(bytes, 30, 4);
    colours_used = LittleEndian(bytes, 46, 4);
  }
  if (l.width <= 0) {
    Fail(path, "corrupt BMP: a width of " + std::to_string(l.width) + " px (must be at least 1)");
  }
  if (height == 0 || height == INT32_MIN) {
    Fail(path, "corrupt BMP: a height of " + std::to_string(height) +
                   " px (must be at least 1, or negative for a top-down bitmap)");
  }
  l.height = height < 0 ? -height : height;
  if (planes != 1) {
    Fail(path, "corrupt BMP: " + std::to_string(planes) + " colour planes (must be 1)");
  }
  if (l.compression > kBmpBitfields) {
    Fail(path, "unsupported BMP: compression " + BmpCompressionName(l.compression) +
                   " (supported: none, bit fields, RLE8, RLE4)");
  }
  const auto one_of = [&](std::initializer_list<int> bit_counts) {
    return std::find(bit_counts.begin(), bit_counts.end(), l.bits) != bit_counts.end();
  };
  bool readable = false;
  if (core) {
    readable = one_of({1, 4, 8, 24, 32});
  } else if (l.compression == kBmpRgb) {
    readable = one_of({1, 4, 8, 16, 24, 32});
  } else if (l.compression == kBmpBitfields) {
    readable = one_of({16, 32});
  } else {
    readable = l.bits == (l.compression == kBmpRle8 ? 8 : 4);
  }
  if (!readable) {
    Fail(path, "unsupported BMP: " + std::to_string(l.bits) + " bits per pixel with compression " +
                   BmpCompressionName(l.compression) +
                   " (supported: 1, 4, 8, 16, 24 or 32 bits uncompressed, 16 or 32 with bit "
                   "fields, 8 with RLE8, 4 with RLE4)");
  }
  CheckPixelCap(path, static_cast<uint64_t>(l.width), static_cast<uint64_t>(l.height));
  uint64_t header_end = 14 + dib_bytes;
  if (l.bits <= 8) {
    if (colours_used > 256) {
      Fail(path,
           "corrupt BMP: a palette of " + std::to_string(colours_used) + " colours (at most 256)");
    }
    const uint64_t entries = colours_used == 0 ? uint64_t{1} << l.bits : colours_used;
    header_end += entries * (core ? 3 : 4);
  } else if (l.bits == 16 && l.compression == kBmpBitfields) {
    if (n < header_end + 12) truncated(header_end + 12);
    const uint32_t red = LittleEndian(bytes, header_end, 4);
    const uint32_t green = LittleEndian(bytes, header_end + 4, 4);
    const uint32_t blue = LittleEndian(bytes, header_end + 8, 4);
    if (blue != 0x1f || !((green == 0x3e0 && red == 0x7c00) || (green == 0x7e0 && red == 0xf800))) {
      char masks[96];
      std::snprintf(masks, sizeof masks, "red %#x, green %#x, blue %#x", red, green, blue);
      Fail(path, std::string("unsupported BMP: 16-bit bit fields with masks ") + masks +
                     " (supported: 5-5-5 and 5-6-5)");
    }
    header_end += 12;
  }
  if (n < header_end) truncated(header_end);
  header->width = static_cast<int>(l.width);
  header->height = static_cast<int>(l.height);
  return l;
}

// The run-length coded pixel data of an RLE8 or RLE4 BMP, walked code by code as OpenCV's decoder
// walks it (its position in the row and its row count, not its pixels): refuses a file that ends
// before the decoder has filled its rows (it would read past the end and print its error) and a
// run that overflows its row (which the decoder refuses with no reason given).
void CheckBmpRle(const std::string& path, const std::string& bytes, const BmpLayout& l) {
  const bool rle8 = l.compression == kBmpRle8;
  const char* kind = rle8 ? "RLE8" : "RLE4";
  const uint64_t n = bytes.size();
  const int64_t width = l.width;
  const int64_t height = l.height;
  const auto at = [&](uint64_t i) {
    return static_cast<int64_t>(static_cast<unsigned char>(bytes[i]));
  };
  uint64_t pos = l.pixel_offset;
  int64_t x = 0;  // in the current row, [0, width]
  int64_t y = 0;  // rows finished
  // OpenCV's FillUniColor: `count` pixels from x on, wrapping to the next row at its end.
  const auto fill = [&](int64_t count) {
    do {
      const int64_t end = std::min(x + count, width);
      count -= end - x;
      x = end;
      if (x >= width) {
        x = 0;
        if (++y >= height) break;
      }
    } while (count > 0);
  };
  const auto need = [&](uint64_t bytes_needed) {
    if (pos + bytes_needed <= n) return;
    Fail(path, "truncated BMP: " + std::to_string(n) + " bytes, its " + kind + " data ends after " +
                   std::to_string(y) + " of its " + std::to_string(height) + " rows");
  };
  const auto overflow = [&](int64_t pixels) {
    Fail(path, std::string("corrupt BMP: its ") + kind + " data at byte " +
                   std::to_string(pos - 2) + " puts " + std::to_string(pixels) +
                   " pixels from column " + std::to_string(x) + " into a row of " +
                   std::to_string(width));
  };
  bool row_just_ended = false;  // RLE8: the last run ended a row, so an end-of-line code is void
  while (true) {
    need(2);
    const int64_t count = at(pos);
    const int64_t code = at(pos + 1);
    pos += 2;
    if (count != 0) {  // a run of `count` pixels of one colour (or, RLE4, two alternating)
      if (x + count > width) overflow(count);
      if (rle8) {
        const int64_t y_before = y;
        fill(count);
        row_just_ended = y != y_before;
        if (y >= height) return;
      } else {
        x += count;
      }
    } else if (code > 2) {  // `code` literal pixels, padded to a whole number of 16-bit words
      if (x + code > width) overflow(code);
      const uint64_t literal_bytes = rle8 ? static_cast<uint64_t>((code + 1) & ~1)
                                          : static_cast<uint64_t>(((code + 1) / 2 + 1) & ~1);
      need(literal_bytes);
      pos += literal_bytes;
      x += code;
      row_just_ended = false;
    } else {  // 0: end of line, 1: end of bitmap, 2: delta (dx, dy)
      int64_t skip = width - x;
      if (rle8) {
        int64_t rows = height - y;
        if (code != 0 || !row_just_ended || skip < width) {
          if (code == 2) {
            need(2);
            skip = at(pos);
            rows = at(pos + 1);
            pos += 2;
          }
          if (code != 0) skip += rows * width;
          if (y >= height) return;
          fill(skip);
          if (y >= height) return;
        }
        row_just_ended = false;
        if (y >= height) return;
      } else {
        if (code == 2) {
          need(2);
          skip = at(pos);  // OpenCV's RLE4 decoder ignores the delta's rows
          pos += 2;
        }
        fill(skip);
        if (y >= height) return;
      }
    }
  }
}

// Refuses a BMP whose data ends before what its header promises: for uncompressed pixels, the
// rows (each padded to 4 bytes) from bfOffBits; for RLE, see CheckBmpRle.
void CheckBmpComplete(const std::string& path, const std::string& bytes, const BmpLayout& l) {
  if (l.compression == kBmpRle8 || l.compression == kBmpRle4) {
    CheckBmpRle(path, bytes, l);
    return;
  }
  const uint64_t row_bytes = (static_cast<uint64_t>(l.width) * l.bits + 31) / 32 * 4;
  const uint64_t needed = l.pixel_offset + row_bytes * static_cast<uint64_t>(l.height);
  if (bytes.size() < needed) {
    Fail(path, "truncated BMP: " + std::to_string(bytes.size()) + " bytes, its header needs " +
                   std::to_string(needed) + " (" + std::to_string(l.height) + " rows of " +
                   std::to_string(row_bytes) + " bytes from byte " +
                   std::to_string(l.pixel_offset) + ")");
  }
}

class BmpImageCodec final : public ImageCodec {
 public:
  const char* Name() const override { return "BMP"; }
  // Any file starting "BM", as for OpenCV's BMP decoder.
  bool Recognizes(const EncodedFile& file) const override { return file.StartsWith("BM", 2); }
  void ReadHeader(const EncodedFile& file, ImageHeader* header) const override {
    ReadBmpHeader(file.path, ReadEncodedFile(file), header);
  }
  void Decode(const EncodedFile& file, cv::Mat* out) const override;
  std::vector<std::string> WriteExtensions() const override { return {".bmp"}; }
  std::vector<int> WritableTypes() const override { return {CV_8UC1, CV_8UC3}; }
  void Encode(const std::string& path,
              const std::string& ext,
              const cv::Mat& image) const override {
    EncodeWithOpenCv(path, ext, image, {});
  }
};

void BmpImageCodec::Decode(const EncodedFile& file, cv::Mat* out) const {
  const std::string bytes = ReadEncodedFile(file);
  ImageHeader header;
  CheckBmpComplete(file.path, bytes, ReadBmpHeader(file.path, bytes, &header));
  DecodeCheckedWithOpenCv(file.path, bytes, "BMP", out);
}

}  // namespace

const ImageCodec& BmpCodec() {
  static const BmpImageCodec codec;
  return codec;
}

}  // namespace codecs
}  // namespace fringe
