#include "imaging/codecs/codec.h"

#include <algorithm>
#include <cassert>
#include <cctype>
#include <climits>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "util/atomic_file.h"

namespace fringe {
namespace codecs {
namespace {

// Files larger than this are not read into memory for decoding (cv::imdecode takes an int size).
constexpr uintmax_t kMaxEncodedBytes = INT_MAX;

}  // namespace

bool EncodedFile::StartsWith(const char* magic, size_t n, size_t at) const {
  return head_bytes >= at + n && std::memcmp(head + at, magic, n) == 0;
}

void ImageCodec::ReadHeader(const EncodedFile& /*file*/, ImageHeader* /*header*/) const {}

std::vector<std::string> ImageCodec::WriteExtensions() const { return {}; }

std::vector<int> ImageCodec::WritableTypes() const { return {}; }

void ImageCodec::Encode(const std::string& /*path*/,
                        const std::string& /*ext*/,
                        const cv::Mat& /*image*/) const {
  assert(false && "WriteImage chose a codec that writes no extension");
}

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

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

std::string ReadEncodedFile(const EncodedFile& file) {
  if (file.bytes > kMaxEncodedBytes) {
    Fail(file.path, "file too large to decode: " + std::to_string(file.bytes) + " bytes (at most " +
                        std::to_string(kMaxEncodedBytes) + " for formats other than TIFF)");
  }
  return ReadFileToString(file.path);
}

void AllocateImage(const std::string& path, int rows, int cols, int type, cv::Mat* out) {
  try {
    out->create(rows, cols, type);
  } catch (const cv::Exception& e) {
    Fail(path, "cannot allocate a " + std::to_string(cols) + " x " + std::to_string(rows) +
                   " image: " + e.err);
  }
}

}  // namespace codecs
}  // namespace fringe
