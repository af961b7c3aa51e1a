// The TIFF reader (imaging/image_io.h, ReadImage's libtiff path): any bytes with a TIFF or
// BigTIFF signature, in a scratch file (the reader takes a path). The outcome must be an image of
// a documented type, or a std::runtime_error. Inputs with another signature are skipped: they go
// to OpenCV's decoders, not to Fringe's code. A DNG (a TIFF with DNG tags) goes on to LibRaw.
//
// The reader admits images up to the pixel cap (FRINGE_MAX_PIXELS, default 2^29 px: up to 4 GiB
// of samples), more than libFuzzer's -rss_limit_mb=1024 (fuzz/run.sh) lets a process hold. So the
// target lowers the cap to 2^24 px unless the environment sets one: the reader then allocates at
// most 128 MiB for the image and as much for a tile, and the cap's own checks are what gets
// fuzzed, not the machine's memory.
#include <cstdlib>
#include <cstring>
#include <opencv2/core.hpp>

#include "fuzz/fuzz_util.h"
#include "imaging/image_io.h"

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
  setenv(fringe::kMaxPixelsVariable, "16777216", /*overwrite=*/0);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const char kSignatures[][4] = {
      {'I', 'I', '*', 0}, {'M', 'M', 0, '*'}, {'I', 'I', '+', 0}, {'M', 'M', 0, '+'}};
  bool tiff = false;
  for (const char* signature : kSignatures) {
    tiff = tiff || (size >= 4 && std::memcmp(data, signature, 4) == 0);
  }
  if (!tiff) return 0;
  static fringe::fuzz::ScratchFile file("input.tif");
  const std::string& path = file.Write(data, size);
  fringe::fuzz::ExpectClearError("tiff", [&] {
    const cv::Mat image = fringe::ReadImage(path);
    const int depth = image.depth();
    FRINGE_FUZZ_CHECK("tiff", !image.empty() && image.dims == 2);
    FRINGE_FUZZ_CHECK("tiff", depth == CV_8U || depth == CV_16U || depth == CV_32F);
    FRINGE_FUZZ_CHECK("tiff", image.channels() == 1 || image.channels() == 3);
    FRINGE_FUZZ_CHECK("tiff", depth != CV_32F || image.channels() == 1);
  });
  return 0;
}
