// Image I/O: TIFF through libtiff (8/16-bit gray and RGB, 32-bit float gray, bit depth kept),
// camera raw and DNG through LibRaw (linear 16-bit, below), JPEG through libjpeg (below),
// everything else OpenCV decodes through cv::imdecode (PNG and BMP after Fringe's own header
// checks), and image references with a channel ("frame.jpg:red", "shot.nef:green").
//
// Each format is a codec of its own behind one internal interface (imaging/codecs/codec.h, as in
// OpenCV's imgcodecs): imaging/codecs/tiff_codec.cc, raw_codec.cc, jpeg_codec.cc, png_codec.cc,
// bmp_codec.cc, and opencv_codec.cc for the rest. image_io.cc tells a file's codec from its first
// bytes (and a raw extension) and an output's codec from its extension, through one table.
// Neither this header nor codec.h includes libtiff's, libjpeg's or LibRaw's.
//
// JPEG. Decoded with libjpeg exactly as cv::imdecode(IMREAD_UNCHANGED) decodes it (the same
// libjpeg-turbo, its default DCT and fancy upsampling; the result is bit-identical): gray is
// CV_8UC1, YCbCr and RGB CV_8UC3 in BGR order, CMYK and YCCK CV_8UC3 in BGR order through
// OpenCV's conversion (each channel k - (255 - c) k / 256 of Adobe's inverted CMYK). Other
// component counts are refused by name. A libjpeg warning that the data is corrupt is a refusal,
// "corrupt JPEG data:" and libjpeg's message (damaged entropy-coded data, extraneous bytes, a scan
// cut short, a broken progression), as is any libjpeg error ("corrupt or unsupported JPEG:", e.g.
// 12-bit samples): libjpeg would decode past such damage and print the warning itself. Warnings
// about metadata (an unknown Adobe transform or JFIF revision, a bad ICC marker, SOS parameters
// some cameras write) are not: the pixels decode as written. Damage that still decodes to valid
// codes cannot be seen by any decoder and reads as what it decodes to.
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
// says what is wrong. Writes are atomic (see util/atomic_file.h): a failed write leaves no
// partial file and the previous file untouched.
//
// Hostile input. Before opening a file the reader stats it and refuses anything but a
// regular, non-empty file (a folder, a FIFO that would block the read, a device). Before
// allocating pixels it reads the image size from the header (libtiff for TIFF, Fringe's own
// bounds-checked parsers for PNG's IHDR, JPEG's SOF and the BMP headers) and refuses an image of
// more pixels than the pixel cap (MaxImagePixels), naming the size and the cap; a PNG or JPEG that
// ends before its last chunk or marker is refused as truncated instead of decoded with missing
// rows. A BMP (any file starting "BM", as for OpenCV) is checked as OpenCV's decoder will read it:
// a DIB header of 12 bytes (OS/2) or of 36 and more, a positive width, a non-zero height (negative
// for top-down), 1 plane, a bit count and compression OpenCV decodes (1, 4, 8, 16, 24, 32 bits
// uncompressed; 16 (5-5-5, 5-6-5) and 32 with bit fields; RLE8; RLE4), a palette of at most 256
// colours, and a file holding the headers, palette and bit masks and then, from bfOffBits, every
// row its header promises (padded to 4 bytes; for RLE, the codes walked as OpenCV's decoder walks
// them): else "truncated BMP: N bytes, its header needs M", "corrupt BMP: ..." or "unsupported
// BMP: ...". Camera raw files are checked against the cap once LibRaw has read their header;
// other formats OpenCV decodes are bounded by OpenCV's own limit (OPENCV_IO_MAX_IMAGE_PIXELS,
// 2^30 by default), its refusal reported with the file's name like any other. For those formats
// (PxM, PFM, Sun raster, Radiance HDR, WebP, JPEG 2000, OpenEXR, DICOM) a file OpenCV's decoder
// fails on can still make OpenCV 4.6 print its own line on stderr (cv::imdecode catches the
// decoder's exception and writes it to std::cerr) before Fringe's error.
#ifndef FRINGE_IMAGING_IMAGE_IO_H_
#define FRINGE_IMAGING_IMAGE_IO_H_

#include <cstdint>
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

// The default pixel cap: 2^29 = 536,870,912 pixels. That is 30 times the 18 MP frames of the
// lab's cameras and 3.5 times the largest single-shot sensors sold (150 MP), so no real frame
// meets it, while the image it admits is at most 3 GiB in memory (16-bit RGB) and the
// detection's float working copies stay within a workstation's RAM. A header claiming 10^10
// pixels, however, is refused before a byte is allocated.
constexpr uint64_t kDefaultMaxPixels = uint64_t{1} << 29;

// The environment variable that overrides the cap, and the largest value it may take (2^40).
constexpr const char* kMaxPixelsVariable = "FRINGE_MAX_PIXELS";
constexpr uint64_t kMaxPixelsLimit = uint64_t{1} << 40;

// The pixel cap in force: FRINGE_MAX_PIXELS when set and not empty (a whole number of pixels in
// [1, 2^40], decimal digits only), else kDefaultMaxPixels. Throws std::runtime_error naming the
// variable, its value and the valid range for any other value.
uint64_t MaxImagePixels();

// What an image file's header says, read without decoding a pixel.
struct ImageHeader {
  std::string format;  // "TIFF", "PNG", "JPEG", "BMP", "camera raw" or "other" (left to OpenCV)
  int width = 0;       // px; 0 when the header was not read (camera raw and "other")
  int height = 0;      // px; 0 likewise
};

// Reads only the header of the file at `path` (a path, not a reference with a channel): the
// checks ReadImage makes before it allocates (a regular, readable, non-empty file; a TIFF, PNG,
// JPEG or BMP signature and a consistent header; a size within MaxImagePixels()). Throws
// std::runtime_error like ReadImage.
ImageHeader ReadImageHeader(const std::string& path);

// Reads the image (and channel) that `reference` names; see ReadImageInto.
cv::Mat ReadImage(const std::string& reference);

// Reads into `*out`, reusing its buffer when size and type already match (cv::Mat::create
// semantics), for batch reads. The format is taken from the file's contents (and a raw
// extension, see above): camera raw and DNG via LibRaw, other TIFF via libtiff
// (strips or tiles, contiguous or separate planes, min-is-black, min-is-white (inverted),
// RGB; extra samples such as alpha dropped; first page only), JPEG via libjpeg (as
// cv::imdecode(IMREAD_UNCHANGED) decodes it, see above), anything else via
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
