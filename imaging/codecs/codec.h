// The codecs behind imaging/image_io.h, one format a file as in OpenCV's imgcodecs: each is an
// ImageCodec that tells its files from their first bytes, checks their headers before a pixel is
// allocated, decodes them and, for the formats Fringe writes, encodes an image. image_io.cc holds
// the table of codecs and dispatches ReadImage, ReadImageHeader and WriteImage through it.
//
// Internal to fringe::imaging: only image_io.cc and the codec files include this header. It names
// no codec library (libtiff, libjpeg, LibRaw): each codec's library stays in its own .cc file.
// The helpers at the end (the error prefix, the pixel cap check, reading an encoded file) are the
// ones every codec shares, so that their messages are written once.
#ifndef FRINGE_IMAGING_CODECS_CODEC_H_
#define FRINGE_IMAGING_CODECS_CODEC_H_

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "imaging/image_io.h"

namespace fringe {
namespace codecs {

// A regular, non-empty file about to be read, and its first bytes (enough for every signature).
struct EncodedFile {
  std::string path;       // as the caller gave it (a path, not a reference with a channel)
  uintmax_t bytes = 0;    // the file's size
  char head[16] = {};     // its first bytes
  size_t head_bytes = 0;  // how many of `head` the file filled (fewer for a short file)

  // Whether the file's bytes from `at` on are the `n` bytes of `magic`.
  bool StartsWith(const char* magic, size_t n, size_t at = 0) const;
};

// One image format. A codec holds no state; every method throws std::runtime_error whose message
// starts with the path (see Fail) for a file or image it refuses.
class ImageCodec {
 public:
  virtual ~ImageCodec() = default;

  // ImageHeader::format for this codec's files: "TIFF", "PNG", "JPEG", "BMP", "camera raw" or
  // "other".
  virtual const char* Name() const = 0;

  // Reading. Whether `file` is in this format, from its first bytes (camera raw: or its name). The
  // table asks the codecs in turn; the first that says yes reads the file.
  virtual bool Recognizes(const EncodedFile& file) const = 0;
  // The checks made before a pixel is allocated (a consistent header, the pixel cap), setting
  // `header`'s size where this format's header gives it. The default reads nothing and leaves the
  // size 0 (camera raw, and the formats left to OpenCV).
  virtual void ReadHeader(const EncodedFile& file, ImageHeader* header) const;
  // Decodes the whole image into `*out`: gray, or colour in BGR order (see image_io.h).
  virtual void Decode(const EncodedFile& file, cv::Mat* out) const = 0;

  // Writing. The lower-case extensions (".tif") of files written in this format, in the order
  // WriteImage's error message lists them; none for a codec that only reads.
  virtual std::vector<std::string> WriteExtensions() const;
  // The cv::Mat types Encode takes, in the order WriteImage's error message lists them.
  virtual std::vector<int> WritableTypes() const;
  // Writes `image` (2-D, of one of WritableTypes()) to `path` atomically; `ext` is `path`'s
  // lower-case extension, one of WriteExtensions(). The default, for a codec that writes nothing,
  // is never called.
  virtual void Encode(const std::string& path, const std::string& ext, const cv::Mat& image) const;
};

// The codecs, one a file (imaging/codecs/<name>_codec.cc), each a single static instance.
const ImageCodec& CameraRawCodec();  // camera raw and DNG through LibRaw; reads only
const ImageCodec& TiffCodec();       // libtiff
const ImageCodec& PngCodec();        // Fringe's header checks, then OpenCV
const ImageCodec& JpegCodec();       // libjpeg reads, OpenCV writes
const ImageCodec& BmpCodec();        // Fringe's header checks, then OpenCV
const ImageCodec& OpenCvCodec();     // every other file, through cv::imdecode; reads only

// ---------------------------------------------------------------------------------------------
// Helpers the codecs share.

// Throws std::runtime_error("<path>: <what>"), the form of every image error.
[[noreturn]] void Fail(const std::string& path, const std::string& what);

// `path`'s extension with its dot, in lower case (".tif"); empty when it has none.
std::string LowerExtension(const std::string& path);

// Refuses an image of width x height pixels above MaxImagePixels(), before anything is allocated,
// naming the size and the cap (each side below 2^32).
void CheckPixelCap(const std::string& path, uint64_t width, uint64_t height);

// The whole of `file`, for the codecs that decode from memory; refuses a file too large for
// cv::imdecode (INT_MAX bytes).
std::string ReadEncodedFile(const EncodedFile& file);

// out->create(rows, cols, type), refusing an allocation OpenCV cannot make with the image's size.
void AllocateImage(const std::string& path, int rows, int cols, int type, cv::Mat* out);

}  // namespace codecs
}  // namespace fringe

#endif  // FRINGE_IMAGING_CODECS_CODEC_H_
