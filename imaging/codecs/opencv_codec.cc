// Every format no other codec recognises (PxM, PFM, Sun raster, Radiance HDR, WebP, JPEG 2000,
// OpenEXR, DICOM, ...), decoded by cv::imdecode(IMREAD_UNCHANGED) and bounded by OpenCV's own
// size limit (OPENCV_IO_MAX_IMAGE_PIXELS); and the decode and encode the PNG, BMP and JPEG codecs
// share. Reads only.
#include "imaging/codecs/opencv_codec.h"

#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "imaging/codecs/codec.h"
#include "util/atomic_file.h"

namespace fringe {
namespace codecs {
namespace {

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

// cv::imdecode(IMREAD_UNCHANGED) of `bytes` into `*out`: false when OpenCV returns no image,
// and a refusal naming OpenCV's reason when its decoder throws.
bool ImdecodeInto(const std::string& path, const std::string& bytes, cv::Mat* out) {
  // cv::imdecode only reads the buffer; the Mat header needs a non-const pointer.
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  try {
    cv::imdecode(buffer, cv::IMREAD_UNCHANGED, out);
  } catch (const cv::Exception& e) {
    Fail(path, "not an image OpenCV can decode: " + e.err);
  }
  return !out->empty();
}

// Keeps a decoded image's gray or BGR channels (drops alpha), refusing depths and channel counts
// Fringe does not read.
void KeepGrayOrBgr(const std::string& path, cv::Mat* out) {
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

// The refusal of a file OpenCV cannot decode and no Fringe codec recognised: its first bytes, and
// the signature its extension promises.
[[noreturn]] void FailUndecodable(const EncodedFile& file) {
  const std::string& path = file.path;
  const std::string ext = LowerExtension(path);
  const std::string first = "first bytes " + HexBytes(file.head, file.head_bytes);
  if (ext == ".tif" || ext == ".tiff") {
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

class OpenCvImageCodec final : public ImageCodec {
 public:
  const char* Name() const override { return "other"; }
  // Last in the table: every file the codecs before it did not recognise.
  bool Recognizes(const EncodedFile& /*file*/) const override { return true; }
  void Decode(const EncodedFile& file, cv::Mat* out) const override {
    if (!ImdecodeInto(file.path, ReadEncodedFile(file), out)) FailUndecodable(file);
    KeepGrayOrBgr(file.path, out);
  }
};

}  // namespace

void DecodeCheckedWithOpenCv(const std::string& path,
                             const std::string& bytes,
                             const char* format,
                             cv::Mat* out) {
  if (!ImdecodeInto(path, bytes, out)) {
    Fail(path, std::string("corrupt ") + format +
                   ": OpenCV cannot decode it (its header is sound, its data is not)");
  }
  KeepGrayOrBgr(path, out);
}

void EncodeWithOpenCv(const std::string& path,
                      const std::string& ext,
                      const cv::Mat& image,
                      const std::vector<int>& params) {
  std::vector<uchar> encoded;
  bool ok = false;
  try {
    ok = cv::imencode(ext, image, encoded, params);
  } catch (const cv::Exception& e) {
    Fail(path, "cannot encode the image: " + e.err);
  }
  if (!ok) Fail(path, "cannot encode the image as " + ext.substr(1));
  WriteFileAtomic(path, std::string(encoded.begin(), encoded.end()));
}

const ImageCodec& OpenCvCodec() {
  static const OpenCvImageCodec codec;
  return codec;
}

}  // namespace codecs
}  // namespace fringe
