// The public face of imaging/image_io.h: image references with a channel, the pixel cap, and
// ReadImage, ReadImageHeader and WriteImage dispatched through the table of codecs
// (imaging/codecs/codec.h), one format a codec.
#include "imaging/image_io.h"

#include <sys/stat.h>

#include <array>
#include <cassert>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "imaging/codecs/codec.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using codecs::EncodedFile;
using codecs::Fail;
using codecs::ImageCodec;

constexpr const char* kKnownChannels = "red, green, blue, gray";

// The codecs in the order they are asked whether they recognise a file: camera raw first (a raw
// extension wins over the TIFF signature most raw files have), then the signatures Fringe checks
// itself, and OpenCV last, which takes every file. WriteImage takes the first codec that writes
// the path's extension, and lists the extensions in this order when none does.
const std::array<const ImageCodec*, 6>& Codecs() {
  static const std::array<const ImageCodec*, 6> kCodecs = {
      &codecs::CameraRawCodec(), &codecs::TiffCodec(), &codecs::PngCodec(),
      &codecs::JpegCodec(),      &codecs::BmpCodec(),  &codecs::OpenCvCodec()};
  return kCodecs;
}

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

// Checks `path` and reads its first bytes, to tell its format.
EncodedFile OpenEncodedFile(const std::string& path) {
  EncodedFile f;
  f.path = path;
  f.bytes = CheckRegularFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, std::string("cannot open: ") + std::strerror(errno));
  in.read(f.head, sizeof(f.head));
  f.head_bytes = static_cast<size_t>(in.gcount());
  return f;
}

// The codec that reads `file`: the first in the table that recognises it.
const ImageCodec& ReaderOf(const EncodedFile& file) {
  for (const ImageCodec* codec : Codecs()) {
    if (codec->Recognizes(file)) return *codec;
  }
  assert(false && "the last codec recognises every file");
  return codecs::OpenCvCodec();
}

// Reads the whole image stored at `path`, choosing the decoder from the file's first bytes.
void ReadFileInto(const std::string& path, cv::Mat* out) {
  const EncodedFile file = OpenEncodedFile(path);
  ReaderOf(file).Decode(file, out);
}

// The codec that writes files of extension `ext` (lower case), or nullptr.
const ImageCodec* WriterOf(const std::string& ext) {
  for (const ImageCodec* codec : Codecs()) {
    for (const std::string& written : codec->WriteExtensions()) {
      if (ext == written) return codec;
    }
  }
  return nullptr;
}

// ", "-separated: every extension a codec writes (".tif, .tiff, .png, ...").
std::string WrittenExtensions() {
  std::string list;
  for (const ImageCodec* codec : Codecs()) {
    for (const std::string& ext : codec->WriteExtensions()) {
      list += (list.empty() ? "" : ", ") + ext;
    }
  }
  return list;
}

// Refuses an image `codec` cannot write as `ext`: empty, not 2-D, or of a type it does not take.
void CheckWritable(const std::string& path,
                   const std::string& ext,
                   const ImageCodec& codec,
                   const cv::Mat& image) {
  if (image.empty()) Fail(path, "cannot write an empty image");
  const int type = image.type();
  bool supported = false;
  std::string allowed;
  for (int writable : codec.WritableTypes()) {
    supported = supported || type == writable;
    allowed += (allowed.empty() ? "" : ", ") + cv::typeToString(writable);
  }
  if (image.dims != 2 || !supported) {
    Fail(path, "cannot write a " + cv::typeToString(type) + " image as " + ext.substr(1) +
                   " (supported: " + allowed + ")");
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
  const EncodedFile file = OpenEncodedFile(path);
  const ImageCodec& codec = ReaderOf(file);
  ImageHeader header;
  header.format = codec.Name();
  codec.ReadHeader(file, &header);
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
  const std::string ext = codecs::LowerExtension(path);
  const ImageCodec* codec = WriterOf(ext);
  if (codec == nullptr) {
    Fail(path, "cannot write: " +
                   (ext.empty() ? std::string("no file extension")
                                : "unknown image format '" + ext + "'") +
                   " (supported: " + WrittenExtensions() + ")");
  }
  CheckWritable(path, ext, *codec, image);
  codec->Encode(path, ext, image);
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
