// JPEG: read with libjpeg, decoded as cv::imdecode(IMREAD_UNCHANGED) decodes it (the same
// libjpeg-turbo, its default DCT and fancy upsampling) but with a warning of corrupt data refusing
// the file and nothing printed; written with OpenCV's encoder at quality 95. Before libjpeg sees a
// file, Fringe's own bounds-checked walk of its markers reads the frame size (for the pixel cap)
// and refuses a file cut short.
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "imaging/codecs/codec.h"
#include "imaging/codecs/opencv_codec.h"

// After <cstdio>: jpeglib.h uses FILE and size_t without declaring them. libjpeg-turbo's, for
// its JCS_EXT_BGR output; jerror.h (standalone) for its message codes, which say which warnings
// refuse a file.
#include <jerror.h>
#include <jpeglib.h>
#ifndef JCS_EXTENSIONS
#error "imaging/codecs/jpeg_codec.cc needs libjpeg-turbo's jpeglib.h (JCS_EXT_BGR)"
#endif

namespace fringe {
namespace codecs {
namespace {

// ---------------------------------------------------------------------------------------------
// The marker structure, walked by Fringe before libjpeg decodes.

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
  AllocateImage(path, height, width, type, out);
  std::vector<uint8_t> cmyk_row;
  if (cinfo.num_components == 4) cmyk_row.resize(static_cast<size_t>(width) * 4);
  if (!JpegDecodeRows(&d, out, cmyk_row.empty() ? nullptr : cmyk_row.data())) {
    Fail(path, JpegFailure(d.errors));
  }
}

class JpegImageCodec final : public ImageCodec {
 public:
  const char* Name() const override { return "JPEG"; }
  bool Recognizes(const EncodedFile& file) const override {
    return file.StartsWith("\xff\xd8\xff", 3);
  }
  void ReadHeader(const EncodedFile& file, ImageHeader* header) const override {
    ReadJpegHeader(file.path, ReadEncodedFile(file), header);
  }
  void Decode(const EncodedFile& file, cv::Mat* out) const override {
    ReadJpegInto(file.path, ReadEncodedFile(file), out);
  }
  std::vector<std::string> WriteExtensions() const override { return {".jpg", ".jpeg"}; }
  std::vector<int> WritableTypes() const override { return {CV_8UC1, CV_8UC3}; }
  void Encode(const std::string& path,
              const std::string& ext,
              const cv::Mat& image) const override {
    EncodeWithOpenCv(path, ext, image, {cv::IMWRITE_JPEG_QUALITY, 95});
  }
};

}  // namespace

const ImageCodec& JpegCodec() {
  static const JpegImageCodec codec;
  return codec;
}

}  // namespace codecs
}  // namespace fringe
