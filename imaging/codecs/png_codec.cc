// PNG: Fringe's own bounds-checked checks of the signature, the IHDR header (size, pixel cap) and
// every chunk up to IEND (lengths and CRCs), then OpenCV's decoder; written by OpenCV's encoder.
#include <array>
#include <cstdint>
#include <fstream>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "imaging/codecs/codec.h"
#include "imaging/codecs/opencv_codec.h"

namespace fringe {
namespace codecs {
namespace {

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

class PngImageCodec final : public ImageCodec {
 public:
  const char* Name() const override { return "PNG"; }
  bool Recognizes(const EncodedFile& file) const override {
    return file.StartsWith("\x89PNG\r\n\x1a\n", 8);
  }
  void ReadHeader(const EncodedFile& file, ImageHeader* header) const override;
  void Decode(const EncodedFile& file, cv::Mat* out) const override;
  std::vector<std::string> WriteExtensions() const override { return {".png"}; }
  std::vector<int> WritableTypes() const override { return {CV_8UC1, CV_16UC1, CV_8UC3, CV_16UC3}; }
  void Encode(const std::string& path,
              const std::string& ext,
              const cv::Mat& image) const override {
    EncodeWithOpenCv(path, ext, image, {});
  }
};

// Only the signature and IHDR: the header needs no more of the file.
void PngImageCodec::ReadHeader(const EncodedFile& file, ImageHeader* header) const {
  std::ifstream in(file.path, std::ios::binary);
  std::string bytes(33, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  bytes.resize(static_cast<size_t>(in.gcount()));
  ReadPngHeader(file.path, bytes, header);
}

void PngImageCodec::Decode(const EncodedFile& file, cv::Mat* out) const {
  const std::string bytes = ReadEncodedFile(file);
  ImageHeader header;
  ReadPngHeader(file.path, bytes, &header);
  CheckPngComplete(file.path, bytes);
  DecodeCheckedWithOpenCv(file.path, bytes, "PNG", out);
}

}  // namespace

const ImageCodec& PngCodec() {
  static const PngImageCodec codec;
  return codec;
}

}  // namespace codecs
}  // namespace fringe
