#include "imaging/image_io.h"

#include <libraw/libraw.h>
#include <sys/stat.h>
#include <tiffio.h>

#include <algorithm>
#include <array>
#include <cassert>
#include <cctype>
#include <cerrno>
#include <climits>
#include <csetjmp>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "util/atomic_file.h"

// After <cstdio>: jpeglib.h uses FILE and size_t without declaring them. libjpeg-turbo's, for
// its JCS_EXT_BGR output; jerror.h (standalone) for its message codes, which say which warnings
// refuse a file.
#include <jerror.h>
#include <jpeglib.h>
#ifndef JCS_EXTENSIONS
#error "imaging/image_io.cc needs libjpeg-turbo's jpeglib.h (JCS_EXT_BGR)"
#endif

namespace fringe {
namespace {

namespace fs = std::filesystem;

constexpr const char* kKnownChannels = "red, green, blue, gray";
constexpr const char* kTiffDepths = "(supported: 8, 16, 32-bit float)";

// Strips of about 1 MiB: few enough for fast sequential reads, small enough for readers that
// buffer one strip.
constexpr size_t kTargetStripBytes = size_t{1} << 20;
// Above this many pixel bytes a classic TIFF's 32-bit offsets may overflow: write BigTIFF.
constexpr uint64_t kBigTiffThresholdBytes = uint64_t{3} << 30;
// The TIFF reader's caps besides the pixel cap, checked before anything is allocated (a
// compressed file, or its tiles, can claim any size in a few bytes): an image's decoded samples
// at most 8 bytes a pixel under the pixel cap (four 16-bit samples), and a tile at most 2^29
// bytes (512 MiB).
constexpr uint64_t kMaxTiffBytesPerPixel = 8;
constexpr uint64_t kMaxTiffDecodedBytes = uint64_t{1} << 29;

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

std::string LowerExtension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

bool IsTiffExtension(const std::string& ext) { return ext == ".tif" || ext == ".tiff"; }

// ---------------------------------------------------------------------------------------------
// Hostile input: the pixel cap and the checks made before a file is opened or decoded.

// Refuses an image of width x height pixels above the cap, before anything is allocated.
void CheckPixelCap(const std::string& path, uint64_t width, uint64_t height) {
  uint64_t cap = 0;
  try {
    cap = MaxImagePixels();
  } catch (const std::runtime_error& e) {
    Fail(path, std::string("cannot check the pixel cap: ") + e.what());
  }
  const uint64_t pixels = width * height;  // each side is below 2^32: no overflow
  if (pixels <= cap) return;
  char count[32];
  std::snprintf(count, sizeof count, "%.4g", static_cast<double>(pixels));
  Fail(path, std::to_string(width) + " x " + std::to_string(height) + " px (" + count +
                 " pixels) exceeds the pixel cap of " + std::to_string(cap) + " (" +
                 kMaxPixelsVariable + ")");
}

// The formats told apart by their first bytes.
enum class Format { kTiff, kPng, kJpeg, kBmp, kRaw, kOther };

// Files larger than this are not read into memory for OpenCV (cv::imdecode takes an int size).
constexpr uintmax_t kMaxEncodedBytes = INT_MAX;

// Stats `path` without opening it and returns its size: refuses a missing path, a folder, a
// FIFO or device (opening one could block for ever or never end) and an empty file.
uintmax_t CheckRegularFile(const std::string& path) {
  if (path.empty()) throw std::runtime_error("cannot read an image: empty path");
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int error = errno;
    if (error == ENOENT || error == ENOTDIR) Fail(path, "file does not exist");
    Fail(path, std::string("cannot read: ") + std::strerror(error));
  }
  if (S_ISDIR(st.st_mode)) Fail(path, "is a folder, not an image file");
  if (!S_ISREG(st.st_mode)) {
    const char* kind = S_ISFIFO(st.st_mode)   ? "a FIFO (named pipe)"
                       : S_ISCHR(st.st_mode)  ? "a character device"
                       : S_ISBLK(st.st_mode)  ? "a block device"
                       : S_ISSOCK(st.st_mode) ? "a socket"
                                              : "a special file";
    Fail(path, std::string("is ") + kind + ", not a regular image file");
  }
  if (st.st_size == 0) Fail(path, "empty file (0 bytes)");
  return static_cast<uintmax_t>(st.st_size);
}

// The first bytes of a file in hex, for messages about signatures ("00 50 4e 47").
std::string HexBytes(const char* head, size_t size) {
  std::string hex;
  char byte[4];
  for (size_t i = 0; i < size && i < 8; ++i) {
    std::snprintf(byte, sizeof byte, "%s%02x", i ? " " : "", static_cast<unsigned char>(head[i]));
    hex += byte;
  }
  return hex;
}

uint32_t BigEndian32(const std::string& bytes, size_t at) {
  const auto b = [&](size_t i) {
    return static_cast<uint32_t>(static_cast<unsigned char>(bytes[i]));
  };
  return (b(at) << 24) | (b(at + 1) << 16) | (b(at + 2) << 8) | b(at + 3);
}

// A PNG's size from its IHDR chunk (`bytes` holds at least the file's first 33 bytes, or all of
// it); refuses a header that is cut short, malformed or over the pixel cap.
void ReadPngHeader(const std::string& path, const std::string& bytes, ImageHeader* header) {
  constexpr size_t kHeaderBytes = 33;  // signature 8, IHDR length 4, type 4, data 13, CRC 4
  if (bytes.size() < kHeaderBytes) {
    Fail(path, "truncated PNG: " + std::to_string(bytes.size()) +
                   " bytes, fewer than the signature and IHDR header need (33)");
  }
  if (BigEndian32(bytes, 8) != 13 || bytes.compare(12, 4, "IHDR") != 0) {
    Fail(path, "corrupt PNG: the first chunk is not a 13-byte IHDR header");
  }
  const uint32_t width = BigEndian32(bytes, 16);
  const uint32_t height = BigEndian32(bytes, 20);
  constexpr uint32_t kPngMaxSide = 0x7fffffffu;  // the PNG specification's bound
  if (width == 0 || height == 0 || width > kPngMaxSide || height > kPngMaxSide) {
    Fail(path, "corrupt PNG: IHDR size " + std::to_string(width) + " x " + std::to_string(height) +
                   " px (each side must be in [1, 2^31 - 1])");
  }
  CheckPixelCap(path, width, height);
  header->width = static_cast<int>(width);
  header->height = static_cast<int>(height);
}

// CRC-32 as PNG chunks use it (ISO 3309: polynomial 0xedb88320, reflected), table-driven.
uint32_t PngCrc(const char* data, size_t n) {
  static const std::array<uint32_t, 256> kTable = [] {
    std::array<uint32_t, 256> table{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xedb88320u ^ (c >> 1) : c >> 1;
      table[i] = c;
    }
    return table;
  }();
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c = kTable[(c ^ static_cast<unsigned char>(data[i])) & 0xffu] ^ (c >> 8);
  }
  return c ^ 0xffffffffu;
}

// Refuses a PNG whose chunks end before its IEND chunk (a file cut short, which libpng reports
// only as a failed read or decodes with missing rows) or whose chunk fails its CRC (damaged
// bytes, which libpng would report on stderr on its own).
void CheckPngComplete(const std::string& path, const std::string& bytes) {
  const size_t n = bytes.size();
  size_t pos = 8;
  while (true) {
    if (pos + 12 > n) {
      Fail(path,
           "truncated PNG: the file ends at byte " + std::to_string(n) + " before its IEND chunk");
    }
    const uint64_t length = BigEndian32(bytes, pos);
    const std::string type = bytes.substr(pos + 4, 4);
    if (pos + 12 + length > n) {
      Fail(path, "truncated PNG: its '" + type + "' chunk at byte " + std::to_string(pos) +
                     " needs " + std::to_string(length) + " bytes, but the file ends at byte " +
                     std::to_string(n));
    }
    if (PngCrc(bytes.data() + pos + 4, 4 + length) != BigEndian32(bytes, pos + 8 + length)) {
      Fail(path, "corrupt PNG: its '" + type + "' chunk at byte " + std::to_string(pos) +
                     " fails its CRC (damaged bytes)");
    }
    if (type == "IEND") return;
    pos += 12 + length;
  }
}

// A JPEG's size from its start-of-frame marker, walking the markers before it (bounds-checked;
// `bytes` is the whole file). Leaves the size 0 when no frame header precedes the first scan, and
// leaves a damaged marker structure to libjpeg and the truncation check.
void ReadJpegHeader(const std::string& path, const std::string& bytes, ImageHeader* header) {
  const size_t n = bytes.size();
  const auto at = [&](size_t i) {
    return static_cast<unsigned>(static_cast<unsigned char>(bytes[i]));
  };
  size_t pos = 2;
  while (pos + 4 <= n && at(pos) == 0xFF) {
    while (pos < n && at(pos) == 0xFF) ++pos;  // fill bytes
    if (pos + 3 > n) return;
    const unsigned marker = at(pos++);
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no payload
    if (marker == 0xD9 || marker == 0xDA) return;  // end of image or start of scan: no frame
    const size_t length = (at(pos) << 8) | at(pos + 1);
    if (length < 2) return;
    const bool frame = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                       marker != 0xCC;  // SOF0-SOF15 but DHT, JPG and DAC
    if (frame) {
      if (length < 8 || pos + 7 > n) {
        Fail(path, "truncated JPEG: the file ends inside its frame header");
      }
      const uint32_t height = (at(pos + 3) << 8) | at(pos + 4);
      const uint32_t width = (at(pos + 5) << 8) | at(pos + 6);
      if (width == 0) Fail(path, "corrupt JPEG: its frame header gives a width of 0 px");
      if (height == 0) return;  // the height comes later (a DNL marker): left to libjpeg
      CheckPixelCap(path, width, height);
      header->width = static_cast<int>(width);
      header->height = static_cast<int>(height);
      return;
    }
    pos += length;
  }
}

// ---------------------------------------------------------------------------------------------
// BMP: the headers checked here the way OpenCV's decoder reads them (it throws, and prints on
// stderr, when a read runs past the end of the file), the pixel data decoded by OpenCV.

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

// Camera raw extensions that go to LibRaw whatever the file's first bytes (most are TIFF-like).
bool IsRawExtension(const std::string& ext) {
  static const char* const kRawExtensions[] = {".nef", ".cr2", ".cr3", ".arw", ".raf",
                                               ".orf", ".rw2", ".dng", ".pef", ".srw"};
  for (const char* raw : kRawExtensions) {
    if (ext == raw) return true;
  }
  return false;
}

// ---------------------------------------------------------------------------------------------
// Camera raw and DNG: LibRaw (thread-safe libraw_r).

// DNG's LinearRaw photometric interpretation (DNG 1.4 spec; libtiff defines no name for it).
constexpr uint16_t kPhotometricLinearRaw = 34892;

// True for the raw formats whose first bytes are not a plain TIFF header: Fujifilm RAF,
// Olympus ORF, Panasonic RW2 and Canon CR3 (an ISO base media file of brand "crx ").
bool HasRawSignature(const char* head, size_t size) {
  const auto starts = [&](const char* magic, size_t n, size_t at = 0) {
    return size >= at + n && std::memcmp(head + at, magic, n) == 0;
  };
  return starts("FUJIFILM", 8) || starts("IIRO", 4) || starts("IIRS", 4) || starts("MMOR", 4) ||
         starts("IIU\0", 4) || starts("ftypcrx ", 8, 4);
}

// True when the open TIFF is a DNG: its first IFD has the DNGVersion tag, or its photometric
// interpretation is CFA or LinearRaw (raw sensor data that only a raw decoder can render).
bool IsDngTiff(TIFF* tif) {
  uint8_t* version = nullptr;
  if (TIFFGetField(tif, TIFFTAG_DNGVERSION, &version) && version != nullptr) return true;
  uint16_t photometric = 0;
  return TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric) &&
         (photometric == PHOTOMETRIC_CFA || photometric == kPhotometricLinearRaw);
}

// LibRaw reports damaged data through a callback (it would print to stderr by default); this
// collects what it says for the exception.
struct RawDiagnostics {
  std::string data_errors;
  bool out_of_memory = false;
};

void RawDataError(void* data, const char* /*file*/, const int offset) {
  auto* diagnostics = static_cast<RawDiagnostics*>(data);
  if (!diagnostics->data_errors.empty()) return;  // the first one says enough
  diagnostics->data_errors =
      offset < 0 ? "unexpected end of file" : "corrupt data at byte " + std::to_string(offset);
}

void RawMemoryError(void* data, const char* /*file*/, const char* /*where*/) {
  static_cast<RawDiagnostics*>(data)->out_of_memory = true;
}

// Decodes a camera raw file or DNG into linear 16-bit sensor colour (see image_io.h).
void ReadRawInto(const std::string& path, cv::Mat* out) {
  RawDiagnostics diagnostics;
  // LibRaw's state is several hundred KiB: too large for the stack.
  auto raw = std::make_unique<LibRaw>();
  raw->set_dataerror_handler(&RawDataError, &diagnostics);
  raw->set_memerror_handler(&RawMemoryError, &diagnostics);
  const auto check = [&](int code, const std::string& stage) {
    if (code == LIBRAW_SUCCESS && diagnostics.data_errors.empty()) return;
    std::string what =
        "camera raw (LibRaw " + std::string(LibRaw::version()) + "): " + stage + ": ";
    if (code != LIBRAW_SUCCESS) {
      what += libraw_strerror(code);
      if (!diagnostics.data_errors.empty()) what += " (" + diagnostics.data_errors + ")";
    } else {
      what += "truncated or corrupt raw data: " + diagnostics.data_errors;
    }
    if (diagnostics.out_of_memory) what += " (out of memory)";
    Fail(path, what);
  };

  libraw_output_params_t& params = raw->imgdata.params;
  params.output_bps = 16;
  params.gamm[0] = 1.0;  // linear: power 1, no toe
  params.gamm[1] = 1.0;
  params.no_auto_bright = 1;         // white level maps to full scale, whatever the histogram
  params.adjust_maximum_thr = 0.0f;  // keep the file's white level (no data-driven maximum)
  params.bright = 1.0f;
  params.highlight = 0;      // clip at the white level
  params.output_color = 0;   // raw sensor colour: no colour matrix mixes the channels
  params.user_qual = 3;      // AHD demosaicing (dcraw's and LibRaw's default)
  params.user_flip = 0;      // the sensor's pixel grid, like EXIF orientation elsewhere
  params.use_camera_wb = 1;  // as shot, if the file has it (see below)

  const int opened = raw->open_file(path.c_str());
  if (opened == LIBRAW_FILE_UNSUPPORTED || opened == LIBRAW_IO_ERROR) {
    check(opened, "cannot open (not a camera raw file LibRaw knows, or a truncated one)");
  }
  check(opened, "cannot open");
  // LibRaw has read the header: refuse an image over the cap before unpacking allocates it.
  CheckPixelCap(path, raw->imgdata.sizes.width, raw->imgdata.sizes.height);
  const float* as_shot = raw->imgdata.color.cam_mul;
  if (!(as_shot[0] > 0.0f && as_shot[1] > 0.0f && as_shot[2] > 0.0f)) {
    params.use_camera_wb = 0;  // no white balance rather than LibRaw's daylight guess
    for (float& mul : params.user_mul) mul = 1.0f;
  }
  check(raw->unpack(), "cannot unpack the raw data");
  check(raw->dcraw_process(), "cannot process the raw data");
  int width = 0;
  int height = 0;
  int colors = 0;
  int bits = 0;
  raw->get_mem_image_format(&width, &height, &colors, &bits);
  if (width <= 0 || height <= 0 || bits != 16 || (colors != 1 && colors != 3)) {
    Fail(path, "unsupported camera raw: LibRaw made a " + std::to_string(width) + " x " +
                   std::to_string(height) + " image of " + std::to_string(colors) + " colours at " +
                   std::to_string(bits) + " bits (supported: 1 or 3, 16 bits)");
  }
  try {
    out->create(height, width, CV_MAKETYPE(CV_16U, colors));
  } catch (const cv::Exception& e) {
    Fail(path, "cannot allocate a " + std::to_string(width) + " x " + std::to_string(height) +
                   " image: " + e.err);
  }
  check(raw->copy_mem_image(out->data, static_cast<int>(out->step[0]), 1), "cannot copy the image");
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

TiffLayout ReadTiffLayout(TIFF* tif, const std::string& path) {
  const std::string corrupt = "truncated or corrupt TIFF: ";
  const std::string unsupported = "unsupported TIFF: ";
  uint32_t width = 0;
  uint32_t height = 0;
  if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &width) ||
      !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &height) || width == 0 || height == 0) {
    Fail(path, corrupt + "missing or zero image size");
  }
  CheckPixelCap(path, width, height);  // before the layout is checked or anything allocated
  if (width > INT_MAX || height > INT_MAX) {
    Fail(path, unsupported + std::to_string(width) + " x " + std::to_string(height) +
                   " pixels is too large");
  }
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
  // image (fuzz/regressions.md: 134217744 x 16 tiles for a 20 x 18 image asked for 2 GiB).
  if (static_cast<uint64_t>(tile_bytes) > kMaxTiffDecodedBytes) {
    Fail(path, "unsupported TIFF: tiles of " + std::to_string(tile_width) + " x " +
                   std::to_string(tile_height) + " pixels (" + std::to_string(tile_bytes) +
                   " bytes) are above the reader's cap of " + std::to_string(kMaxTiffDecodedBytes) +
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

void ReadTiffInto(const std::string& path, uintmax_t file_bytes, cv::Mat* out) {
  BeginTiffCall();
  TiffPtr tif(TIFFOpen(path.c_str(), "r"));
  if (!tif) Fail(path, "truncated or corrupt TIFF: " + TiffMessage(path));
  if (IsDngTiff(tif.get())) {
    tif.reset();
    ReadRawInto(path, out);
    return;
  }
  const TiffLayout layout = ReadTiffLayout(tif.get(), path);
  const uint64_t pixel_bytes = static_cast<uint64_t>(layout.width) * layout.height *
                               layout.samples_per_pixel * layout.bytes_per_sample;
  if (!layout.compressed && pixel_bytes > file_bytes) {
    Fail(path, "truncated or corrupt TIFF: " + std::to_string(pixel_bytes) +
                   " bytes of uncompressed pixels do not fit in a file of " +
                   std::to_string(file_bytes) + " bytes");
  }
  try {
    out->create(layout.height, layout.width, CV_MAKETYPE(layout.depth, layout.channels));
  } catch (const cv::Exception& e) {
    Fail(path, "cannot allocate a " + std::to_string(layout.width) + " x " +
                   std::to_string(layout.height) + " image: " + e.err);
  }
  if (TIFFIsTiled(tif.get())) {
    ReadTiffTiles(tif.get(), path, layout, out);
  } else {
    ReadTiffStrips(tif.get(), path, layout, out);
  }
  if (layout.min_is_white) cv::bitwise_not(*out, *out);
}

// ---------------------------------------------------------------------------------------------
// Everything else: cv::imdecode.

// True when `bytes` is a JPEG whose marker structure ends before its end-of-image marker: a file
// cut short, which libjpeg would otherwise decode with the missing rows gray and only a warning.
// Data appended after the end-of-image marker is allowed; structural damage is left to libjpeg.
bool IsTruncatedJpeg(const std::string& bytes) {
  const size_t n = bytes.size();
  const auto at = [&](size_t i) { return static_cast<unsigned char>(bytes[i]); };
  if (n < 3 || at(0) != 0xFF || at(1) != 0xD8) return false;
  size_t pos = 2;
  while (true) {
    if (pos >= n) return true;
    if (at(pos) != 0xFF) return false;
    while (pos < n && at(pos) == 0xFF) ++pos;  // fill bytes
    if (pos >= n) return true;
    const unsigned marker = at(pos++);
    if (marker == 0xD9) return false;                                    // end of image
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no payload
    if (pos + 2 > n) return true;
    const size_t length = (static_cast<size_t>(at(pos)) << 8) | at(pos + 1);
    if (length < 2) return false;
    pos += length;
    if (marker != 0xDA) continue;
    // Start of scan: entropy-coded data runs to the next marker (FF not followed by 00 or RSTn).
    while (true) {
      if (pos >= n) return true;
      const void* ff = std::memchr(bytes.data() + pos, 0xFF, n - pos);
      if (ff == nullptr) return true;
      pos = static_cast<size_t>(static_cast<const char*>(ff) - bytes.data());
      if (pos + 1 >= n) return true;
      const unsigned next = at(pos + 1);
      if (next != 0x00 && (next < 0xD0 || next > 0xD7)) break;
      pos += 2;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// JPEG: libjpeg directly. Through cv::imdecode, libjpeg's default error manager printed its
// warnings about corrupt data on stderr and OpenCV returned the image decoded with garbage; here
// a warning of corrupt data refuses the file like an error does, and nothing is printed. The decode
// is the one OpenCV makes (the same libjpeg, its default DCT and fancy upsampling), so a sound JPEG
// reads bit for bit as it did (tests/imaging/image_io_test.cc compares the two).

// libjpeg's error manager, keeping the message instead of printing it. An error, or the first
// warning, long-jumps back to the setjmp of the phase that called libjpeg (JpegReadHeader,
// JpegDecodeRows): the documented way out of libjpeg. Those phases hold no object with a
// destructor, so the jump skips none.
struct JpegErrorManager {
  jpeg_error_mgr pub;  // first: libjpeg reaches the rest through cinfo->err
  std::jmp_buf jump;
  bool warning = false;  // the message is a warning (corrupt data), not an error
  char message[JMSG_LENGTH_MAX] = {};
};

void JpegErrorExit(j_common_ptr cinfo) {
  auto* errors = reinterpret_cast<JpegErrorManager*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, errors->message);
  std::longjmp(errors->jump, 1);
}

// Whether a libjpeg warning means the pixels are not the camera's: damaged entropy data, a scan
// cut short, a broken progression. The others are about metadata Fringe does not use (an unknown
// Adobe transform code or JFIF revision, a bad ICC marker, SOS parameters some cameras write) and
// the pixels decode as written: those files are read.
bool JpegWarningSpoilsPixels(int code) {
  switch (code) {
    case JWRN_ADOBE_XFORM:
    case JWRN_JFIF_MAJOR:
    case JWRN_NOT_SEQUENTIAL:
    case JWRN_BOGUS_ICC:
      return false;
    default:
      return true;
  }
}

// Trace messages (msg_level >= 0) and warnings about metadata are dropped; a warning that the data
// is corrupt (which libjpeg would paper over) ends the decode.
void JpegEmitMessage(j_common_ptr cinfo, int msg_level) {
  if (msg_level >= 0 || !JpegWarningSpoilsPixels(cinfo->err->msg_code)) return;
  auto* errors = reinterpret_cast<JpegErrorManager*>(cinfo->err);
  errors->warning = true;
  ++cinfo->err->num_warnings;
  (*cinfo->err->format_message)(cinfo, errors->message);
  std::longjmp(errors->jump, 1);
}

void JpegOutputMessage(j_common_ptr /*cinfo*/) {}  // never prints

// A decompressor destroyed however the decode ends (jpeg_destroy_decompress is a no-op on one
// that jpeg_create_decompress never set up).
struct JpegDecompressor {
  jpeg_decompress_struct cinfo{};
  JpegErrorManager errors;
  JpegDecompressor() {
    cinfo.err = jpeg_std_error(&errors.pub);
    errors.pub.error_exit = JpegErrorExit;
    errors.pub.emit_message = JpegEmitMessage;
    errors.pub.output_message = JpegOutputMessage;
  }
  ~JpegDecompressor() { jpeg_destroy_decompress(&cinfo); }
  JpegDecompressor(const JpegDecompressor&) = delete;
  JpegDecompressor& operator=(const JpegDecompressor&) = delete;
};

// The one-line reason for a refusal, from what libjpeg said.
std::string JpegFailure(const JpegErrorManager& errors) {
  std::string message = errors.message;
  const std::string libjpeg_prefix = "Corrupt JPEG data: ";
  if (message.rfind(libjpeg_prefix, 0) == 0) message.erase(0, libjpeg_prefix.size());
  return (errors.warning ? "corrupt JPEG data: " : "corrupt or unsupported JPEG: ") + message;
}

// Sets up `d` on the encoded `bytes` and reads the headers up to the first scan. False when
// libjpeg refused (d->errors says why).
bool JpegReadHeader(JpegDecompressor* d, const std::string& bytes) {
  if (setjmp(d->errors.jump) != 0) return false;
  jpeg_create_decompress(&d->cinfo);
  jpeg_mem_src(&d->cinfo, reinterpret_cast<const unsigned char*>(bytes.data()),
               static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&d->cinfo, TRUE);
  return true;
}

// CMYK to BGR as OpenCV's JPEG decoder converts it (Adobe's inverted CMYK, which is what libjpeg
// gives for CMYK and YCCK files): each of red, green, blue is k - (255 - c) k / 256, c its cyan,
// magenta or yellow, in integers.
void CmykRowToBgr(const uint8_t* cmyk, int pixels, uint8_t* bgr) {
  for (int x = 0; x < pixels; ++x, cmyk += 4, bgr += 3) {
    const int k = cmyk[3];
    bgr[0] = static_cast<uint8_t>(k - (((255 - cmyk[2]) * k) >> 8));
    bgr[1] = static_cast<uint8_t>(k - (((255 - cmyk[1]) * k) >> 8));
    bgr[2] = static_cast<uint8_t>(k - (((255 - cmyk[0]) * k) >> 8));
  }
}

// Decodes every row into `out` (allocated to the image's size and type; out_color_space set),
// through `cmyk_row` (one row of 4 samples a pixel) for CMYK, straight into `out` otherwise. False
// when libjpeg refused (d->errors says why).
bool JpegDecodeRows(JpegDecompressor* d, cv::Mat* out, uint8_t* cmyk_row) {
  if (setjmp(d->errors.jump) != 0) return false;
  jpeg_decompress_struct* cinfo = &d->cinfo;
  jpeg_start_decompress(cinfo);
  while (cinfo->output_scanline < cinfo->output_height) {
    uint8_t* row = out->ptr(static_cast<int>(cinfo->output_scanline));
    JSAMPROW target = cmyk_row != nullptr ? cmyk_row : row;
    if (jpeg_read_scanlines(cinfo, &target, 1) != 1) {  // cannot happen with a memory source
      std::snprintf(d->errors.message, sizeof d->errors.message, "libjpeg returned no row");
      return false;
    }
    if (cmyk_row != nullptr) CmykRowToBgr(cmyk_row, out->cols, row);
  }
  jpeg_finish_decompress(cinfo);
  return true;
}

// Decodes the JPEG `bytes` (the whole file at `path`) into `*out`: gray CV_8UC1; YCbCr or RGB
// CV_8UC3 in BGR order; CMYK and YCCK CV_8UC3 in BGR order as OpenCV converts them. The pixel cap
// is checked from the frame header before anything is allocated.
void ReadJpegInto(const std::string& path, const std::string& bytes, cv::Mat* out) {
  ImageHeader header;
  ReadJpegHeader(path, bytes, &header);
  if (IsTruncatedJpeg(bytes)) Fail(path, "truncated JPEG: the file ends before its last marker");
  JpegDecompressor d;
  if (!JpegReadHeader(&d, bytes)) Fail(path, JpegFailure(d.errors));
  jpeg_decompress_struct& cinfo = d.cinfo;
  CheckPixelCap(path, cinfo.image_width, cinfo.image_height);
  int type = CV_8UC1;
  switch (cinfo.num_components) {
    case 1:
      cinfo.out_color_space = JCS_GRAYSCALE;
      break;
    case 3:
      cinfo.out_color_space = JCS_EXT_BGR;
      type = CV_8UC3;
      break;
    case 4:
      cinfo.out_color_space = JCS_CMYK;
      type = CV_8UC3;
      break;
    default:
      Fail(path, "unsupported JPEG: " + std::to_string(cinfo.num_components) +
                     " colour components (supported: 1 gray, 3 colour, 4 CMYK or YCCK)");
  }
  const int width = static_cast<int>(cinfo.image_width);
  const int height = static_cast<int>(cinfo.image_height);
  std::vector<uint8_t> cmyk_row;
  try {
    out->create(height, width, type);
    if (cinfo.num_components == 4) cmyk_row.resize(static_cast<size_t>(width) * 4);
  } catch (const cv::Exception& e) {
    Fail(path, "cannot allocate a " + std::to_string(width) + " x " + std::to_string(height) +
                   " image: " + e.err);
  }
  if (!JpegDecodeRows(&d, out, cmyk_row.empty() ? nullptr : cmyk_row.data())) {
    Fail(path, JpegFailure(d.errors));
  }
}

// The whole encoded file at `path` (of `file_bytes`), for the readers that decode from memory.
std::string ReadEncodedFile(const std::string& path, uintmax_t file_bytes) {
  if (file_bytes > kMaxEncodedBytes) {
    Fail(path, "file too large to decode: " + std::to_string(file_bytes) + " bytes (at most " +
                   std::to_string(kMaxEncodedBytes) + " for formats other than TIFF)");
  }
  return ReadFileToString(path);
}

// Decodes a PNG, BMP or any other format but TIFF and JPEG with OpenCV: PNG and BMP headers are
// checked here first (the cap, truncation, BMP layouts OpenCV cannot read), the rest is left to
// OpenCV and its own size limit.
void ReadWithOpenCvInto(const std::string& path,
                        uintmax_t file_bytes,
                        Format format,
                        const char* head,
                        size_t head_bytes,
                        cv::Mat* out) {
  std::string bytes = ReadEncodedFile(path, file_bytes);
  ImageHeader header;
  if (format == Format::kPng) {
    ReadPngHeader(path, bytes, &header);
    CheckPngComplete(path, bytes);
  } else if (format == Format::kBmp) {
    CheckBmpComplete(path, bytes, ReadBmpHeader(path, bytes, &header));
  }
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1, bytes.data());
  try {
    cv::imdecode(buffer, cv::IMREAD_UNCHANGED, out);
  } catch (const cv::Exception& e) {
    Fail(path, "not an image OpenCV can decode: " + e.err);
  }
  if (out->empty()) {
    const std::string ext = LowerExtension(path);
    const std::string first = "first bytes " + HexBytes(head, head_bytes);
    if (format == Format::kPng || format == Format::kBmp) {
      Fail(path, std::string("corrupt ") + (format == Format::kPng ? "PNG" : "BMP") +
                     ": OpenCV cannot decode it (its header is sound, its data is not)");
    }
    if (IsTiffExtension(ext)) {
      Fail(path, "truncated or corrupt TIFF: not a TIFF file (no TIFF signature: " + first +
                     ", a TIFF starts 49 49 2a 00 or 4d 4d 00 2a)");
    }
    const std::string expected = ext == ".png"                     ? ", a PNG starts 89 50 4e 47"
                                 : ext == ".jpg" || ext == ".jpeg" ? ", a JPEG starts ff d8 ff"
                                 : ext == ".bmp"                   ? ", a BMP starts 42 4d"
                                                                   : "";
    Fail(path, "not an image OpenCV can decode (unknown format, truncated or corrupt: " + first +
                   expected + ")");
  }
  const int depth = out->depth();
  if (depth != CV_8U && depth != CV_16U && depth != CV_32F) {
    Fail(path, "unsupported image type " + cv::typeToString(out->type()) +
                   " (supported: 8-bit, 16-bit, 32-bit float)");
  }
  const cv::Mat decoded = *out;  // keeps the decoded buffer alive while *out is replaced
  switch (out->channels()) {
    case 1:
    case 3:
      break;
    case 2:  // gray + alpha
      cv::extractChannel(decoded, *out, 0);
      break;
    case 4:  // BGRA
      cv::cvtColor(decoded, *out, cv::COLOR_BGRA2BGR);
      break;
    default:
      Fail(path, "unsupported image: " + std::to_string(out->channels()) + " channels");
  }
  if (depth == CV_32F && out->channels() != 1) {
    Fail(path, "unsupported image: 32-bit float colour (float is supported for grayscale only)");
  }
}

// The format a file's first bytes (and a raw extension) name.
Format SniffFormat(const std::string& path, const char* head, size_t size) {
  const auto starts = [&](const char* magic, size_t n) {
    return size >= n && std::memcmp(head, magic, n) == 0;
  };
  if (IsRawExtension(LowerExtension(path)) || HasRawSignature(head, size)) return Format::kRaw;
  if (starts("II*\0", 4) || starts("MM\0*", 4) || starts("II+\0", 4) || starts("MM\0+", 4)) {
    return Format::kTiff;
  }
  if (starts("\x89PNG\r\n\x1a\n", 8)) return Format::kPng;
  if (starts("\xff\xd8\xff", 3)) return Format::kJpeg;
  if (starts("BM", 2)) return Format::kBmp;  // OpenCV's BMP decoder takes any file starting so
  return Format::kOther;
}

// The first bytes of an existing regular file, to tell its format.
struct FileHead {
  uintmax_t bytes = 0;  // the file's size
  char head[16] = {};
  size_t head_bytes = 0;
  Format format = Format::kOther;
};

FileHead OpenFileHead(const std::string& path) {
  FileHead f;
  f.bytes = CheckRegularFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, std::string("cannot open: ") + std::strerror(errno));
  in.read(f.head, sizeof(f.head));
  f.head_bytes = static_cast<size_t>(in.gcount());
  f.format = SniffFormat(path, f.head, f.head_bytes);
  return f;
}

// Reads the whole image stored at `path`, choosing the decoder from the file's first bytes.
void ReadFileInto(const std::string& path, cv::Mat* out) {
  const FileHead f = OpenFileHead(path);
  switch (f.format) {
    case Format::kRaw:
      ReadRawInto(path, out);
      return;
    case Format::kTiff:
      ReadTiffInto(path, f.bytes, out);
      return;
    case Format::kJpeg:
      ReadJpegInto(path, ReadEncodedFile(path, f.bytes), out);
      return;
    case Format::kPng:
    case Format::kBmp:
    case Format::kOther:
      ReadWithOpenCvInto(path, f.bytes, f.format, f.head, f.head_bytes, out);
      return;
  }
}

// Puts `channel` of `image` into `*out`; `reference` names the image in errors.
void SelectChannel(const cv::Mat& image,
                   Channel channel,
                   const std::string& reference,
                   cv::Mat* out) {
  if (channel == Channel::kAll || (channel == Channel::kGray && image.channels() == 1)) {
    image.copyTo(*out);
    return;
  }
  if (image.channels() != 3) {
    Fail(reference, "channel '" + ToString(channel) +
                        "' needs a colour image, but the image is "
                        "grayscale (1 channel)");
  }
  switch (channel) {
    case Channel::kGray:
      cv::cvtColor(image, *out, cv::COLOR_BGR2GRAY);
      return;
    case Channel::kBlue:
      cv::extractChannel(image, *out, 0);
      return;
    case Channel::kGreen:
      cv::extractChannel(image, *out, 1);
      return;
    case Channel::kRed:
      cv::extractChannel(image, *out, 2);
      return;
    case Channel::kAll:
      break;
  }
}

}  // namespace

std::string ToString(Channel channel) {
  switch (channel) {
    case Channel::kAll:
      return "all";
    case Channel::kRed:
      return "red";
    case Channel::kGreen:
      return "green";
    case Channel::kBlue:
      return "blue";
    case Channel::kGray:
      return "gray";
  }
  return "unknown";
}

Channel ChannelFromString(const std::string& name) {
  for (Channel channel :
       {Channel::kAll, Channel::kRed, Channel::kGreen, Channel::kBlue, Channel::kGray}) {
    if (name == ToString(channel)) return channel;
  }
  throw std::runtime_error("unknown channel '" + name + "' (known: all, " + kKnownChannels + ")");
}

ImageReference ParseImageReference(const std::string& reference) {
  const size_t colon = reference.rfind(':');
  std::error_code error;
  if (colon == std::string::npos || fs::exists(reference, error)) return {reference, Channel::kAll};
  const std::string suffix = reference.substr(colon + 1);
  for (Channel channel : {Channel::kRed, Channel::kGreen, Channel::kBlue, Channel::kGray}) {
    if (suffix == ToString(channel)) return {reference.substr(0, colon), channel};
  }
  if (suffix.find('/') != std::string::npos) return {reference, Channel::kAll};
  throw std::runtime_error(reference + ": no such file, and '" + suffix +
                           "' is not a channel (known channels: " + kKnownChannels + ")");
}

uint64_t MaxImagePixels() {
  const char* text = std::getenv(kMaxPixelsVariable);
  if (text == nullptr || *text == '\0') return kDefaultMaxPixels;
  const std::string value = text;
  uint64_t cap = 0;
  bool ok = value.size() <= 13;  // 2^40 has 13 digits
  for (char c : value) {
    if (!ok || c < '0' || c > '9') {
      ok = false;
      break;
    }
    cap = 10 * cap + static_cast<uint64_t>(c - '0');
  }
  if (!ok || cap < 1 || cap > kMaxPixelsLimit) {
    throw std::runtime_error(std::string(kMaxPixelsVariable) + " = '" + value +
                             "': must be a whole number of pixels in [1, " +
                             std::to_string(kMaxPixelsLimit) + "] (default " +
                             std::to_string(kDefaultMaxPixels) + ")");
  }
  return cap;
}

ImageHeader ReadImageHeader(const std::string& path) {
  const FileHead f = OpenFileHead(path);
  ImageHeader header;
  switch (f.format) {
    case Format::kRaw:
      header.format = "camera raw";
      return header;
    case Format::kTiff: {
      header.format = "TIFF";
      BeginTiffCall();
      TiffPtr tif(TIFFOpen(path.c_str(), "r"));
      if (!tif) Fail(path, "truncated or corrupt TIFF: " + TiffMessage(path));
      uint32_t width = 0;
      uint32_t height = 0;
      if (!TIFFGetField(tif.get(), TIFFTAG_IMAGEWIDTH, &width) ||
          !TIFFGetField(tif.get(), TIFFTAG_IMAGELENGTH, &height) || width == 0 || height == 0) {
        Fail(path, "truncated or corrupt TIFF: missing or zero image size");
      }
      CheckPixelCap(path, width, height);
      if (width > INT_MAX || height > INT_MAX) {
        Fail(path, "unsupported TIFF: " + std::to_string(width) + " x " + std::to_string(height) +
                       " pixels is too large");
      }
      header.width = static_cast<int>(width);
      header.height = static_cast<int>(height);
      return header;
    }
    case Format::kPng: {
      header.format = "PNG";
      std::ifstream in(path, std::ios::binary);
      std::string bytes(33, '\0');
      in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      bytes.resize(static_cast<size_t>(in.gcount()));
      ReadPngHeader(path, bytes, &header);
      return header;
    }
    case Format::kJpeg:
      header.format = "JPEG";
      ReadJpegHeader(path, ReadEncodedFile(path, f.bytes), &header);
      return header;
    case Format::kBmp:
      header.format = "BMP";
      ReadBmpHeader(path, ReadEncodedFile(path, f.bytes), &header);
      return header;
    case Format::kOther:
      break;
  }
  header.format = "other";
  return header;
}

cv::Mat ReadImage(const std::string& reference) {
  cv::Mat image;
  ReadImageInto(reference, &image);
  return image;
}

void ReadImageInto(const std::string& reference, cv::Mat* out) {
  assert(out != nullptr);
  const ImageReference parsed = ParseImageReference(reference);
  if (parsed.channel == Channel::kAll) {
    ReadFileInto(parsed.path, out);
    return;
  }
  // A channel is cut from the whole image, decoded into a per-thread buffer that is reused too.
  thread_local cv::Mat whole;
  ReadFileInto(parsed.path, &whole);
  SelectChannel(whole, parsed.channel, reference, out);
}

void WriteImage(const std::string& path, const cv::Mat& image) {
  if (path.empty()) throw std::runtime_error("cannot write an image: empty output path");
  const std::string ext = LowerExtension(path);
  const bool tiff = IsTiffExtension(ext);
  const bool png = ext == ".png";
  const bool jpeg = ext == ".jpg" || ext == ".jpeg";
  const bool bmp = ext == ".bmp";
  if (!tiff && !png && !jpeg && !bmp) {
    Fail(path, "cannot write: " +
                   (ext.empty() ? std::string("no file extension")
                                : "unknown image format '" + ext + "'") +
                   " (supported: .tif, .tiff, .png, .jpg, .jpeg, .bmp)");
  }
  if (image.empty()) Fail(path, "cannot write an empty image");
  const int type = image.type();
  const bool gray_or_bgr = image.channels() == 1 || image.channels() == 3;
  bool supported = false;
  std::string allowed;
  if (tiff) {
    supported =
        type == CV_32FC1 || (gray_or_bgr && (image.depth() == CV_8U || image.depth() == CV_16U));
    allowed = "CV_8UC1, CV_16UC1, CV_32FC1, CV_8UC3, CV_16UC3";
  } else if (png) {
    supported = gray_or_bgr && (image.depth() == CV_8U || image.depth() == CV_16U);
    allowed = "CV_8UC1, CV_16UC1, CV_8UC3, CV_16UC3";
  } else {
    supported = gray_or_bgr && image.depth() == CV_8U;
    allowed = "CV_8UC1, CV_8UC3";
  }
  if (image.dims != 2 || !supported) {
    Fail(path, "cannot write a " + cv::typeToString(type) + " image as " + ext.substr(1) +
                   " (supported: " + allowed + ")");
  }

  if (!tiff) {
    std::vector<int> params;
    if (jpeg) params = {cv::IMWRITE_JPEG_QUALITY, 95};
    std::vector<uchar> encoded;
    bool ok = false;
    try {
      ok = cv::imencode(ext, image, encoded, params);
    } catch (const cv::Exception& e) {
      Fail(path, "cannot encode the image: " + e.err);
    }
    if (!ok) Fail(path, "cannot encode the image as " + ext.substr(1));
    WriteFileAtomic(path, std::string(encoded.begin(), encoded.end()));
    return;
  }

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

double FullScale(const cv::Mat& image) {
  switch (image.depth()) {
    case CV_8U:
      return 255.0;
    case CV_16U:
      return 65535.0;
    case CV_32F:
      return 1.0;
  }
  throw std::runtime_error("FullScale: unsupported image type " + cv::typeToString(image.type()) +
                           " (supported: 8-bit, 16-bit, 32-bit float)");
}

cv::Mat ToUnitFloat(const cv::Mat& image) {
  if (image.empty()) throw std::runtime_error("ToUnitFloat: empty image");
  cv::Mat unit;
  image.convertTo(unit, CV_32F, 1.0 / FullScale(image));
  return unit;
}

}  // namespace fringe
