// Camera raw and DNG through LibRaw (its thread-safe libraw_r), decoded linear in the light:
// 16-bit, gamma 1, the file's black level at 0 and its white level at 65535, the sensor's own
// colour (no colour matrix), the camera's as-shot white balance when the file has it, AHD
// demosaicing, the sensor grid kept (see imaging/image_io.h). Reads only.
#include <libraw/libraw.h>

#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "imaging/codecs/codec.h"

namespace fringe {
namespace codecs {
namespace {

// Camera raw extensions that go to LibRaw whatever the file's first bytes (most are TIFF-like).
bool IsRawExtension(const std::string& ext) {
  static const char* const kRawExtensions[] = {".nef", ".cr2", ".cr3", ".arw", ".raf",
                                               ".orf", ".rw2", ".dng", ".pef", ".srw"};
  for (const char* raw : kRawExtensions) {
    if (ext == raw) return true;
  }
  return false;
}

// True for the raw formats whose first bytes are not a plain TIFF header: Fujifilm RAF,
// Olympus ORF, Panasonic RW2 and Canon CR3 (an ISO base media file of brand "crx ").
bool HasRawSignature(const EncodedFile& file) {
  return file.StartsWith("FUJIFILM", 8) || file.StartsWith("IIRO", 4) ||
         file.StartsWith("IIRS", 4) || file.StartsWith("MMOR", 4) || file.StartsWith("IIU\0", 4) ||
         file.StartsWith("ftypcrx ", 8, 4);
}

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
  AllocateImage(path, height, width, CV_MAKETYPE(CV_16U, colors), out);
  check(raw->copy_mem_image(out->data, static_cast<int>(out->step[0]), 1), "cannot copy the image");
}

class CameraRawImageCodec final : public ImageCodec {
 public:
  const char* Name() const override { return "camera raw"; }
  // A raw extension (any case) or a raw signature. A DNG named otherwise has a TIFF signature: the
  // TIFF codec recognises it and hands it back here once libtiff has seen its tags.
  bool Recognizes(const EncodedFile& file) const override {
    return IsRawExtension(LowerExtension(file.path)) || HasRawSignature(file);
  }
  // No ReadHeader: ImageHeader gives no size for camera raw. Decode checks the pixel cap once
  // LibRaw has read the header, before it unpacks.
  void Decode(const EncodedFile& file, cv::Mat* out) const override { ReadRawInto(file.path, out); }
};

}  // namespace

const ImageCodec& CameraRawCodec() {
  static const CameraRawImageCodec codec;
  return codec;
}

}  // namespace codecs
}  // namespace fringe
