// The hostile image corpus: broken, mislabelled, enormous and unusual image files,
// generated (libtiff and OpenCV writers, then byte surgery on headers and lengths) rather than
// kept as binaries. Each case says what it is and what `fringe` must do with it: read it (and
// at what size), or refuse it with one error line naming the file and what is wrong.
//
// Layout of the corpus folder:
//   DIR/images/   regular files, usable as fuzzer seeds
//   DIR/special/  what is not a regular readable file: a folder, a FIFO, a file of mode 000
#ifndef FRINGE_TESTS_HOSTILE_IMAGE_CORPUS_H_
#define FRINGE_TESTS_HOSTILE_IMAGE_CORPUS_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace fringe {
namespace testing {

// The size of the corpus's sound images (px): small enough that a detection of one takes
// milliseconds, large enough for a few grains of kCorpusRadiusPx.
constexpr int kCorpusImagePx = 96;
constexpr double kCorpusRadiusPx = 12.0;

struct ImageCase {
  std::string name;       // short identifier, e.g. "tiff_cut_50"
  std::string what;       // one line: what the file is
  std::string path;       // the file (or folder, FIFO) written, absolute
  std::string reference;  // what the command is given: path, or path:channel
  std::string role;       // which `fringe detect` image it is given as: white, polarized or uv
  bool read = false;      // true: the image must be read; false: refused
  // When read: the size and channels the reader must return.
  int width = 0;
  int height = 0;
  int channels = 0;
  // When refused: texts the one error line must contain besides the path (the reason, the bound).
  std::vector<std::string> names;
  // The refusal rests on file permissions, which a process running as root does not meet.
  bool needs_unprivileged = false;
};

// Writes every case under `dir` (created; existing files of the same names are replaced) and
// returns them, in a fixed order. Deterministic: the same bytes on every call (the noise in the
// images is seeded, seed 17). Also writes DIR/images/gray.png, a sound gray image of
// kCorpusImagePx that a case given as polarized or uv is paired with as the white image.
// Throws std::runtime_error when a file cannot be written.
std::vector<ImageCase> WriteImageCorpus(const std::string& dir);

// The sound white image every case that is not itself the white one is paired with.
std::string CorpusWhiteImage(const std::string& dir);

// `jpeg` (a baseline JPEG) with its entropy-coded data damaged and its markers intact: every byte
// from a third of the way into the first scan to its end XORed with 0x5a, except each 0xff byte,
// the byte after it (a stuffed 0x00 or a restart marker's code) and any that would become 0xff.
// Damage that reaches the end of the scan leaves libjpeg's Huffman decoder out of step where the
// scan ends, which it reports; a few bytes changed mid-scan it often decodes without noticing.
// Throws std::logic_error when `jpeg` has no scan.
std::string CorruptJpegEntropyData(const std::string& jpeg);

// `gray` (CV_8UC1) as an 8-bit RLE8-compressed BMP with a gray palette: each row (bottom-up) as
// runs of equal pixels, an end-of-line code after each, an end-of-bitmap code last.
std::string EncodeRle8Bmp(const cv::Mat& gray);

}  // namespace testing
}  // namespace fringe

#endif  // FRINGE_TESTS_HOSTILE_IMAGE_CORPUS_H_
