// OpenCV's decoders and encoders as the codecs use them: the fallback codec (OpenCvCodec) decodes
// every file no other codec recognises, and the PNG, BMP and JPEG codecs hand their checked files
// or their images to the two functions here.
#ifndef FRINGE_IMAGING_CODECS_OPENCV_CODEC_H_
#define FRINGE_IMAGING_CODECS_OPENCV_CODEC_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace fringe {
namespace codecs {

// Decodes `bytes`, the whole of the file at `path`, with cv::imdecode(IMREAD_UNCHANGED) into
// `*out` as gray or BGR colour (alpha dropped), for a file whose header Fringe's codec for
// `format` ("PNG", "BMP") has checked: OpenCV returning no image then means corrupt data. Refuses
// a depth other than 8, 16 or 32-bit float, and float colour.
void DecodeCheckedWithOpenCv(const std::string& path,
                             const std::string& bytes,
                             const char* format,
                             cv::Mat* out);

// Encodes `image` with cv::imencode in the format of `ext` (".png") and `params`, and writes the
// bytes to `path` atomically.
void EncodeWithOpenCv(const std::string& path,
                      const std::string& ext,
                      const cv::Mat& image,
                      const std::vector<int>& params);

}  // namespace codecs
}  // namespace fringe

#endif  // FRINGE_IMAGING_CODECS_OPENCV_CODEC_H_
