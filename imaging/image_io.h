// Image I/O: TIFF through libtiff (8/16-bit gray and RGB, 32-bit float gray, bit depth kept),
// camera raw and DNG through LibRaw (linear 16-bit, below), everything else OpenCV decodes
// through cv::imdecode, and image references with a channel ("frame.jpg:red", "shot.nef:green").
//
// Camera raw. A file goes to LibRaw when its extension is a raw one (.nef .cr2 .cr3 .arw .raf
// .orf .rw2 .dng .pef .srw, any case), when its first bytes are a RAF, ORF, RW2 or CR3 signature,
// or when it is a TIFF whose first IFD has the DNGVersion tag (50706) or a CFA or LinearRaw
// photometric interpretation (a DNG under any name). The result is linear in the light: 16-bit,
// gamma 1, no auto-brightening and no data-driven white level, so the file's black level maps to
// 0 and its white level to 65535 (times the white-balance gain, clipped). Colour is the sensor's
// own (LibRaw output_color 0, "raw colour"): no colour matrix mixes the channels, so ":green" is
// what the green filters saw, not a linear-sRGB mix with negative lobes of red and blue. White
// balance: the camera's as-shot multipliers when the file has them (normalised so the smallest is
// 1), else none. Bayer and other CFA data are demosaiced with AHD (LibRaw's user_qual 3). The
// sensor grid is kept (the orientation tag is ignored, as EXIF orientation is for JPEG). Colour
// comes out CV_16UC3 in BGR order like every other colour image, monochrome sensors CV_16UC1.
//
// In memory an image is a cv::Mat: gray is CV_8UC1, CV_16UC1 or CV_32FC1; colour is CV_8UC3 or
// CV_16UC3 in OpenCV's BGR order (files keep RGB order; the readers and writers convert). Every
// failure throws std::runtime_error whose message starts with the file path (or reference) and
// says what is wrong. Writes are atomic (see imaging/atomic_file.h): a failed write leaves no
// partial file and the previous file untouched.
#ifndef FRINGE_IMAGING_IMAGE_IO_H_
#define FRINGE_IMAGING_IMAGE_IO_H_

#include <opencv2/core.hpp>
#include <string>

namespace fringe {

// Which part of an image a reference selects.
enum class Channel {
  kAll,    // the image as stored: gray or BGR colour
  kRed,    // one colour channel (error on a gray image)
  kGreen,  //
  kBlue,   //
  kGray,   // luminance of a colour image (cv::COLOR_BGR2GRAY, same depth); a gray image as is
};

// "all", "red", "green", "blue" or "gray".
std::string ToString(Channel channel);

// Inverse of ToString. Throws std::runtime_error listing the known names for any other string.
Channel ChannelFromString(const std::string& name);

// An image file and the channel to take from it.
struct ImageReference {
  std::string path;                 // file to read
  Channel channel = Channel::kAll;  // part of the image to return
};

// Splits "path:channel" at the last ':' when the suffix is red, green, blue or gray. A file
// whose literal name is the whole reference wins over that split. Throws if the literal file
// does not exist and the suffix looks like a misspelt channel (it contains no '/').
ImageReference ParseImageReference(const std::string& reference);

// Reads the image (and channel) that `reference` names; see ReadImageInto.
cv::Mat ReadImage(const std::string& reference);

// Reads into `*out`, reusing its buffer when size and type already match (cv::Mat::create
// semantics), for batch reads. The format is taken from the file's contents (and a raw
// extension, see above): camera raw and DNG via LibRaw, other TIFF via libtiff
// (strips or tiles, contiguous or separate planes, min-is-black, min-is-white (inverted),
// RGB; extra samples such as alpha dropped; first page only), anything else via
// cv::imdecode(IMREAD_UNCHANGED), alpha dropped, EXIF orientation ignored. On failure `*out`
// holds unspecified contents.
void ReadImageInto(const std::string& reference, cv::Mat* out);

// Writes `image` to `path` atomically in the format its extension names (case-insensitive):
// .tif/.tiff (uncompressed; CV_8UC1, CV_16UC1, CV_32FC1, CV_8UC3, CV_16UC3), .png (8/16-bit,
// 1 or 3 channels), .jpg/.jpeg and .bmp (8-bit, 1 or 3 channels). Throws before touching
// `path` for an empty image, an unsupported type or an unknown extension.
void WriteImage(const std::string& path, const cv::Mat& image);

// The intensity of a full-scale pixel: 255 for 8-bit, 65535 for 16-bit, 1.0 for 32-bit float.
// Throws for other depths.
double FullScale(const cv::Mat& image);

// `image` as CV_32F with the same channels, divided by FullScale(image): [0, 1] for integers.
cv::Mat ToUnitFloat(const cv::Mat& image);

}  // namespace fringe

#endif  // FRINGE_IMAGING_IMAGE_IO_H_
