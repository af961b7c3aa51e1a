#include "tests/hostile/image_corpus.h"

#include <sys/stat.h>
#include <tiffio.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "imaging/image_io.h"

namespace fringe {
namespace testing {
namespace {

namespace fs = std::filesystem;

// The side the oversized headers claim: 10^5 px, so 10^10 pixels, 19 times the default cap.
constexpr uint32_t kHugeSidePx = 100000;

void Put(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error(path + ": cannot write");
}

std::string Get(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot read");
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A dark field with five bright disks of kCorpusRadiusPx and seeded noise (seed 17): something
// the detection finds grains in, so that a case that must be read runs the whole command.
cv::Mat GrainsImage(int channels) {
  cv::Mat gray(kCorpusImagePx, kCorpusImagePx, CV_8UC1, cv::Scalar(30));
  const int r = static_cast<int>(kCorpusRadiusPx);
  for (const cv::Point c : {cv::Point(20, 20), cv::Point(60, 22), cv::Point(40, 50),
                            cv::Point(20, 76), cv::Point(74, 72)}) {
    cv::circle(gray, c, r, cv::Scalar(220), cv::FILLED, cv::LINE_AA);
  }
  cv::Mat noise(gray.size(), CV_8UC1);
  cv::RNG rng(17);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 8);
  gray += noise;
  if (channels == 1) return gray;
  // Colour: the channels differ (blue dimmer, red brighter), as in a real colour frame.
  cv::Mat blue, red, bgr;
  gray.convertTo(blue, CV_8U, 0.6);
  gray.convertTo(red, CV_8U, 1.1);  // saturates at 255
  cv::merge(std::vector<cv::Mat>{blue, gray, red}, bgr);
  return bgr;
}

std::string Encode(const std::string& ext, const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (!cv::imencode(ext, image, bytes)) throw std::runtime_error("cannot encode " + ext);
  return std::string(bytes.begin(), bytes.end());
}

// One page of a TIFF written with libtiff directly (the corpus must not depend on the reader's
// own writer for the layouts that writer does not make).
struct TiffPage {
  int width = kCorpusImagePx;
  int height = kCorpusImagePx;
  int bits = 8;
  int format = SAMPLEFORMAT_UINT;
  int compression = COMPRESSION_NONE;
  int tile_px = 0;            // square tiles of this side (a multiple of 16), 0 for one strip
  std::vector<uint8_t> rows;  // height rows of TIFFScanlineSize bytes, gray, host byte order
};

struct TiffCloser {
  void operator()(TIFF* tif) const { TIFFClose(tif); }
};

void WriteTiff(const std::string& path, const std::vector<TiffPage>& pages) {
  std::unique_ptr<TIFF, TiffCloser> tif(TIFFOpen(path.c_str(), "wl"));
  if (!tif) throw std::runtime_error(path + ": libtiff cannot create it");
  TIFF* t = tif.get();
  for (const TiffPage& p : pages) {
    const size_t row_bytes = (static_cast<size_t>(p.width) * p.bits + 7) / 8;
    if (p.rows.size() != row_bytes * p.height) throw std::logic_error("TiffPage: wrong row bytes");
    bool ok = TIFFSetField(t, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(p.width)) &&
              TIFFSetField(t, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(p.height)) &&
              TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, p.bits) &&
              TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, 1) &&
              TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, p.format) &&
              TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK) &&
              TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) &&
              TIFFSetField(t, TIFFTAG_COMPRESSION, p.compression);
    if (pages.size() > 1) {
      ok = ok && TIFFSetField(t, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE) &&
           TIFFSetField(t, TIFFTAG_PAGENUMBER, static_cast<uint16_t>(&p - pages.data()),
                        static_cast<uint16_t>(pages.size()));
    }
    if (p.tile_px > 0) {
      ok = ok && TIFFSetField(t, TIFFTAG_TILEWIDTH, static_cast<uint32_t>(p.tile_px)) &&
           TIFFSetField(t, TIFFTAG_TILELENGTH, static_cast<uint32_t>(p.tile_px));
    } else {
      ok = ok && TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, static_cast<uint32_t>(p.height));
    }
    if (!ok) throw std::runtime_error(path + ": libtiff refused a tag");
    if (p.tile_px > 0) {
      const size_t tile_row = static_cast<size_t>(p.tile_px) * p.bits / 8;
      std::vector<uint8_t> tile(tile_row * p.tile_px);
      for (int y0 = 0; y0 < p.height; y0 += p.tile_px) {
        for (int x0 = 0; x0 < p.width; x0 += p.tile_px) {
          std::fill(tile.begin(), tile.end(), 0);  // the part beyond the image edge
          for (int r = 0; r < p.tile_px && y0 + r < p.height; ++r) {
            const size_t cols = std::min(p.tile_px, p.width - x0);
            std::memcpy(tile.data() + r * tile_row,
                        p.rows.data() + (y0 + r) * row_bytes + x0 * p.bits / 8, cols * p.bits / 8);
          }
          const uint32_t index = TIFFComputeTile(t, x0, y0, 0, 0);
          if (TIFFWriteEncodedTile(t, index, tile.data(), static_cast<tmsize_t>(tile.size())) < 0) {
            throw std::runtime_error(path + ": libtiff cannot write a tile");
          }
        }
      }
    } else {
      std::vector<uint8_t> strip = p.rows;
      if (TIFFWriteEncodedStrip(t, 0, strip.data(), static_cast<tmsize_t>(strip.size())) < 0) {
        throw std::runtime_error(path + ": libtiff cannot write the strip");
      }
    }
    if (!TIFFWriteDirectory(t)) throw std::runtime_error(path + ": libtiff cannot end a page");
  }
}

// `image` (CV_8UC1) as the rows of a TiffPage of `bits` per sample: 1 (bilevel, thresholded at
// the middle, packed most significant bit first), 8 or 32 (the 8-bit value times 2^24).
TiffPage PageOf(const cv::Mat& image, int bits) {
  TiffPage p;
  p.width = image.cols;
  p.height = image.rows;
  p.bits = bits;
  const size_t row_bytes = (static_cast<size_t>(image.cols) * bits + 7) / 8;
  p.rows.assign(row_bytes * image.rows, 0);
  for (int y = 0; y < image.rows; ++y) {
    uint8_t* row = p.rows.data() + y * row_bytes;
    for (int x = 0; x < image.cols; ++x) {
      const uint8_t v = image.at<uint8_t>(y, x);
      if (bits == 1) {
        if (v >= 128) row[x / 8] |= static_cast<uint8_t>(0x80 >> (x % 8));
      } else if (bits == 8) {
        row[x] = v;
      } else {
        const uint32_t wide = static_cast<uint32_t>(v) << 24;
        std::memcpy(row + 4 * x, &wide, 4);
      }
    }
  }
  return p;
}

uint32_t Le32(const std::string& b, size_t at) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[at + i]);
  return v;
}
uint16_t Le16(const std::string& b, size_t at) {
  return static_cast<uint16_t>(static_cast<unsigned char>(b[at]) |
                               (static_cast<unsigned char>(b[at + 1]) << 8));
}
void SetLe(std::string* b, size_t at, uint32_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) (*b)[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}
void SetBe32(std::string* b, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*b)[at + i] = static_cast<char>((v >> (8 * (3 - i))) & 0xff);
}

// Byte surgery on a little-endian classic TIFF: sets the first directory's `tag` to the LONG
// `value`, whatever type it had.
void PatchTiffTag(std::string* tiff, uint16_t tag, uint32_t value) {
  if (tiff->compare(0, 4, std::string("II*\0", 4)) != 0) throw std::logic_error("not a LE TIFF");
  const size_t ifd = Le32(*tiff, 4);
  const uint16_t entries = Le16(*tiff, ifd);
  for (uint16_t i = 0; i < entries; ++i) {
    const size_t e = ifd + 2 + 12 * static_cast<size_t>(i);
    if (Le16(*tiff, e) != tag) continue;
    SetLe(tiff, e + 2, TIFF_LONG, 2);
    SetLe(tiff, e + 4, 1, 4);
    SetLe(tiff, e + 8, value, 4);
    return;
  }
  throw std::logic_error("TIFF tag " + std::to_string(tag) + " not found");
}

// CRC-32 of PNG chunks (ISO 3309, the polynomial 0xedb88320 reflected).
uint32_t Crc32(const char* data, size_t n) {
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c ^= static_cast<unsigned char>(data[i]);
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return c ^ 0xffffffffu;
}

std::string Cut(const std::string& bytes, double fraction) {
  return bytes.substr(0, static_cast<size_t>(static_cast<double>(bytes.size()) * fraction));
}

}  // namespace

std::string CorpusWhiteImage(const std::string& dir) { return dir + "/images/gray.png"; }

std::string CorruptJpegEntropyData(const std::string& jpeg) {
  const auto at = [&](size_t i) { return static_cast<unsigned char>(jpeg[i]); };
  const auto length_at = [&](size_t i) { return (static_cast<size_t>(at(i)) << 8) | at(i + 1); };
  size_t pos = 2;  // after the start-of-image marker: walk the marker segments to the scan
  while (pos + 4 <= jpeg.size() && at(pos) == 0xff && at(pos + 1) != 0xda) {
    pos += 2 + length_at(pos + 2);
  }
  if (pos + 4 > jpeg.size() || at(pos) != 0xff) {
    throw std::logic_error("CorruptJpegEntropyData: no start-of-scan marker");
  }
  const size_t begin = pos + 2 + length_at(pos + 2);  // the entropy-coded data
  const size_t end = jpeg.rfind(std::string("\xff\xd9", 2));
  if (end == std::string::npos || end <= begin) {
    throw std::logic_error("CorruptJpegEntropyData: no end-of-image marker after the scan");
  }
  std::string damaged = jpeg;
  for (size_t i = begin + (end - begin) / 3; i < end; ++i) {
    const unsigned char flipped = at(i) ^ 0x5a;
    if (at(i) == 0xff || at(i - 1) == 0xff || flipped == 0xff) continue;
    damaged[i] = static_cast<char>(flipped);
  }
  return damaged;
}

std::string EncodeRle8Bmp(const cv::Mat& gray) {
  if (gray.type() != CV_8UC1) throw std::logic_error("EncodeRle8Bmp: not CV_8UC1");
  std::string data;
  for (int y = gray.rows - 1; y >= 0; --y) {  // bottom-up
    const uint8_t* row = gray.ptr<uint8_t>(y);
    for (int x = 0; x < gray.cols;) {
      int run = 1;
      while (x + run < gray.cols && run < 255 && row[x + run] == row[x]) ++run;
      data += static_cast<char>(run);
      data += static_cast<char>(row[x]);
      x += run;
    }
    data += std::string("\0\0", 2);  // end of line
  }
  data += std::string("\0\1", 2);                  // end of bitmap
  constexpr uint32_t kOffset = 14 + 40 + 256 * 4;  // file header, BITMAPINFOHEADER, palette
  std::string bmp(kOffset, '\0');
  bmp[0] = 'B';
  bmp[1] = 'M';
  SetLe(&bmp, 2, kOffset + static_cast<uint32_t>(data.size()), 4);  // file size
  SetLe(&bmp, 10, kOffset, 4);                                      // bfOffBits
  SetLe(&bmp, 14, 40, 4);                                           // DIB header size
  SetLe(&bmp, 18, static_cast<uint32_t>(gray.cols), 4);
  SetLe(&bmp, 22, static_cast<uint32_t>(gray.rows), 4);
  SetLe(&bmp, 26, 1, 2);  // planes
  SetLe(&bmp, 28, 8, 2);  // bits per pixel
  SetLe(&bmp, 30, 1, 4);  // BI_RLE8
  SetLe(&bmp, 34, static_cast<uint32_t>(data.size()), 4);
  SetLe(&bmp, 46, 256, 4);                                                       // colours used
  for (uint32_t i = 0; i < 256; ++i) SetLe(&bmp, 54 + 4 * i, i * 0x010101u, 4);  // gray
  return bmp + data;
}

std::vector<ImageCase> WriteImageCorpus(const std::string& dir_in) {
  const std::string dir = fs::absolute(dir_in).lexically_normal().string();
  const std::string images = dir + "/images";
  const std::string special = dir + "/special";
  fs::create_directories(images);
  fs::create_directories(special);
  std::vector<ImageCase> cases;
  const auto refused = [&](const std::string& name, const std::string& file,
                           const std::string& what, std::vector<std::string> names) {
    ImageCase c;
    c.name = name;
    c.what = what;
    c.path = file;
    c.reference = file;
    c.role = "white";
    c.names = std::move(names);
    cases.push_back(c);
    return &cases.back();
  };
  const auto read = [&](const std::string& name, const std::string& file, const std::string& what,
                        int channels) {
    ImageCase* c = refused(name, file, what, {});
    c->read = true;
    c->width = kCorpusImagePx;
    c->height = kCorpusImagePx;
    c->channels = channels;
    return c;
  };

  const cv::Mat gray = GrainsImage(1);
  const cv::Mat bgr = GrainsImage(3);
  const std::string gray_png = Encode(".png", gray);
  Put(CorpusWhiteImage(dir), gray_png);
  Put(images + "/rgb.png", Encode(".png", bgr));
  WriteImage(images + "/gray.tiff", gray);  // uncompressed, one strip group, directory last
  const std::string gray_tiff = Get(images + "/gray.tiff");

  // Sound files, read as they are.
  read("png_gray", CorpusWhiteImage(dir), "a sound 8-bit gray PNG", 1);
  read("tiff_gray", images + "/gray.tiff", "a sound 8-bit gray TIFF", 1);

  // Empty files.
  Put(images + "/empty.tiff", "");
  refused("tiff_empty", images + "/empty.tiff", "an empty .tiff (0 bytes)", {"empty file"});
  Put(images + "/empty.png", "");
  refused("png_empty", images + "/empty.png", "an empty .png (0 bytes)", {"empty file"});

  // Truncated at 1 %, 50 % and 99 % of their bytes.
  for (const auto& [percent, fraction] :
       std::vector<std::pair<std::string, double>>{{"01", 0.01}, {"50", 0.5}, {"99", 0.99}}) {
    const std::string tiff = images + "/cut_" + percent + ".tiff";
    Put(tiff, Cut(gray_tiff, fraction));
    refused("tiff_cut_" + percent, tiff,
            "the gray TIFF cut to " + std::to_string(std::lround(100 * fraction)) +
                " % of its bytes (its directory is at the end)",
            {"truncated or corrupt TIFF"});
    const std::string png = images + "/cut_" + percent + ".png";
    Put(png, Cut(gray_png, fraction));
    refused(
        "png_cut_" + percent, png,
        "the gray PNG cut to " + std::to_string(std::lround(100 * fraction)) + " % of its bytes",
        {"truncated PNG"});
  }

  // Damaged bytes inside the PNG's data: its chunk CRC says so before libpng decodes them.
  std::string damaged_png = gray_png;
  damaged_png[damaged_png.size() / 2] ^= 0x5a;
  Put(images + "/bad_crc.png", damaged_png);
  refused("png_bad_crc", images + "/bad_crc.png", "the gray PNG with one byte of its data changed",
          {"corrupt PNG", "fails its CRC"});

  // BMP: the header's promise of pixel rows is checked before OpenCV decodes (which, short of
  // data, printed its own error on stderr before ours). RLE data is walked as OpenCV reads it.
  const std::string gray_bmp = Encode(".bmp", gray);
  Put(images + "/gray.bmp", gray_bmp);
  read("bmp_gray", images + "/gray.bmp", "a sound 8-bit gray BMP (with a palette)", 1);
  Put(images + "/rgb.bmp", Encode(".bmp", bgr));
  read("bmp_rgb", images + "/rgb.bmp", "a sound 24-bit colour BMP", 3);
  {
    const size_t offset = Le32(gray_bmp, 10);
    const size_t cut = offset + (gray_bmp.size() - offset) / 2;
    Put(images + "/cut_pixels_50.bmp", gray_bmp.substr(0, cut));
    refused("bmp_cut_50", images + "/cut_pixels_50.bmp",
            "the gray BMP cut at 50 % of its pixel data",
            {"truncated BMP",
             std::to_string(cut) + " bytes, its header needs " + std::to_string(gray_bmp.size())});
  }
  const std::string rle_bmp = EncodeRle8Bmp(gray);
  Put(images + "/rle8.bmp", rle_bmp);
  read("bmp_rle8", images + "/rle8.bmp", "a sound RLE8-compressed gray BMP", 1);
  Put(images + "/rle8_cut_50.bmp", Cut(rle_bmp, 0.5));
  refused("bmp_rle8_cut_50", images + "/rle8_cut_50.bmp", "the RLE8 BMP cut to 50 % of its bytes",
          {"truncated BMP", "RLE8 data ends after"});

  // JPEG: decoded with libjpeg, whose warnings about corrupt data refuse the file (through
  // OpenCV they were printed on stderr and the damaged image was used).
  const std::string rgb_jpeg = Encode(".jpg", bgr);
  Put(images + "/gray.jpg", Encode(".jpg", gray));
  read("jpeg_gray", images + "/gray.jpg", "a sound gray JPEG", 1);
  Put(images + "/rgb.jpg", rgb_jpeg);
  read("jpeg_rgb", images + "/rgb.jpg", "a sound colour JPEG", 3);
  Put(images + "/corrupt_body.jpg", CorruptJpegEntropyData(rgb_jpeg));
  refused("jpeg_corrupt_body", images + "/corrupt_body.jpg",
          "the colour JPEG with the last two thirds of its entropy-coded data changed, markers "
          "intact",
          {"corrupt JPEG data"});
  Put(images + "/cut_50.jpg", Cut(rgb_jpeg, 0.5));
  refused("jpeg_cut_50", images + "/cut_50.jpg", "the colour JPEG cut to 50 % of its bytes",
          {"truncated JPEG"});

  // Wrong magic: the first bytes of a sound file overwritten.
  std::string bad_tiff = gray_tiff;
  bad_tiff.replace(0, 4, "XY*\x01", 4);
  Put(images + "/wrong_magic.tiff", bad_tiff);
  refused("tiff_wrong_magic", images + "/wrong_magic.tiff",
          "the gray TIFF with its signature overwritten", {"no TIFF signature", "58 59 2a 01"});
  std::string bad_png = gray_png;
  bad_png[0] = '\0';
  Put(images + "/wrong_magic.png", bad_png);
  refused("png_wrong_magic", images + "/wrong_magic.png",
          "the gray PNG with the first byte of its signature zeroed",
          {"unknown format", "a PNG starts 89 50 4e 47"});

  // Headers claiming 10^5 x 10^5 px over a few hundred bytes of data: refused by the pixel cap
  // from the header, before anything is allocated. The TIFF is deflate-compressed, so that no
  // file-size check would catch it instead.
  {
    const cv::Mat small(16, 16, CV_8UC1, cv::Scalar(100));
    TiffPage page = PageOf(small, 8);
    page.compression = COMPRESSION_ADOBE_DEFLATE;
    WriteTiff(images + "/huge.tiff", {page});
    std::string tiff = Get(images + "/huge.tiff");
    PatchTiffTag(&tiff, TIFFTAG_IMAGEWIDTH, kHugeSidePx);
    PatchTiffTag(&tiff, TIFFTAG_IMAGELENGTH, kHugeSidePx);
    PatchTiffTag(&tiff, TIFFTAG_ROWSPERSTRIP, kHugeSidePx);
    Put(images + "/huge.tiff", tiff);
    std::string png = Encode(".png", small);
    SetBe32(&png, 16, kHugeSidePx);  // IHDR width
    SetBe32(&png, 20, kHugeSidePx);  // IHDR height
    SetBe32(&png, 29, Crc32(png.data() + 12, 17));
    Put(images + "/huge.png", png);
    const std::vector<std::string> cap = {
        "100000 x 100000 px (1e+10 pixels)",
        "exceeds the pixel cap of " + std::to_string(kDefaultMaxPixels), kMaxPixelsVariable};
    refused("tiff_huge", images + "/huge.tiff",
            "a deflate TIFF of 16 x 16 px whose header claims 100000 x 100000", cap);
    refused("png_huge", images + "/huge.png",
            "a PNG of 16 x 16 px whose IHDR claims 100000 x 100000 (CRC fixed)", cap);
    std::string bmp = Encode(".bmp", small);
    SetLe(&bmp, 18, kHugeSidePx, 4);  // width
    SetLe(&bmp, 22, kHugeSidePx, 4);  // height
    Put(images + "/huge.bmp", bmp);
    refused("bmp_huge", images + "/huge.bmp",
            "a BMP of 16 x 16 px whose header claims 100000 x 100000", cap);
  }

  // TIFF layouts: bilevel and 32-bit integer samples are refused by name (no camera frame is
  // either, and no scaling of 32-bit integers to the supported depths is right for every use);
  // several pages and tiles are read (the first page; tiles of 64 px, partial at the edges).
  WriteTiff(images + "/bilevel.tiff", {PageOf(gray, 1)});
  refused("tiff_1bit", images + "/bilevel.tiff", "a 1-bit (bilevel) gray TIFF",
          {"unsupported TIFF", "1 bits per sample"});
  WriteTiff(images + "/uint32.tiff", {PageOf(gray, 32)});
  refused("tiff_uint32", images + "/uint32.tiff", "a 32-bit unsigned integer gray TIFF",
          {"unsupported TIFF", "32-bit integer samples"});
  {
    cv::Mat half;
    cv::resize(gray, half, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    WriteTiff(images + "/multipage.tiff", {PageOf(gray, 8), PageOf(half, 8), PageOf(gray, 8)});
    read("tiff_multipage", images + "/multipage.tiff",
         "a TIFF of 3 pages (96, 48 and 96 px): the first is read", 1);
    TiffPage tiled = PageOf(gray, 8);
    tiled.tile_px = 64;
    WriteTiff(images + "/tiled.tiff", {tiled});
    read("tiff_tiled", images + "/tiled.tiff", "a tiled TIFF (64 px tiles, partial at the edge)",
         1);
  }

  // A JPEG named .tiff: the signature decides, so it is read as the JPEG it is.
  Put(images + "/jpeg_named.tiff", Encode(".jpg", bgr));
  read("jpeg_as_tiff", images + "/jpeg_named.tiff", "a colour JPEG named .tiff", 3);

  // Channels: colour where gray is expected and gray where colour is.
  read("rgb_as_white", images + "/rgb.png", "a colour PNG as the white image (gray or colour)", 3);
  for (const std::string role : {"polarized", "uv"}) {
    ImageCase* c = refused("rgb_as_" + role, images + "/rgb.png",
                           "a colour PNG as the " + role + " image, which must be gray",
                           {"the " + role + " image must be gray", images + "/rgb.png:green"});
    c->role = role;
  }
  {
    ImageCase* c = read("rgb_green_as_polarized", images + "/rgb.png",
                        "the green channel of the colour PNG as the polarized image", 1);
    c->reference = images + "/rgb.png:green";
    c->role = "polarized";
  }
  {
    ImageCase* c = refused("gray_red_channel", CorpusWhiteImage(dir),
                           "the red channel of a gray PNG", {"channel 'red' needs a colour image"});
    c->reference = CorpusWhiteImage(dir) + ":red";
  }

  // Not a regular readable file where a file is expected.
  fs::create_directories(special + "/folder.tiff");
  refused("folder", special + "/folder.tiff", "a folder named .tiff", {"is a folder"});
  const std::string fifo = special + "/fifo.tiff";
  fs::remove(fifo);
  if (mkfifo(fifo.c_str(), 0644) != 0) {
    throw std::runtime_error(fifo + ": mkfifo: " + std::strerror(errno));
  }
  refused("fifo", fifo, "a FIFO named .tiff (opening it would block)",
          {"is a FIFO (named pipe), not a regular image file"});
  const std::string unreadable = special + "/unreadable.tiff";
  if (fs::exists(unreadable)) fs::permissions(unreadable, fs::perms::owner_all);
  Put(unreadable, gray_tiff);
  fs::permissions(unreadable, fs::perms::none);
  refused("unreadable", unreadable, "a sound TIFF of mode 000", {"Permission denied"})
      ->needs_unprivileged = true;
  return cases;
}

}  // namespace testing
}  // namespace fringe
