// Image files for every module that holds pixels in a cv::Mat: PNG, JPEG,
// PPM/PGM and TIFF decoding, PNG and JPEG encoding and the atomic image
// write.
//
// Built on libpng, libjpeg and libtiff directly rather than on OpenCV's
// imgcodecs, whose Debian build loads ~120 shared libraries (GDAL, GDCM,
// poppler, ...) into every process before main(), about 0.2 s per start.
// dlib's loaders (dlib/image_io.h) were the first choice but cannot stand in:
// its png_loader keeps the low byte of 16-bit samples, does not rescale
// 1/2/4-bit grey and drops libpng's error text; save_png has no compression
// level (the sample photos must regenerate bit-identically); its jpeg_loader
// lets libjpeg print warnings on stderr.
//
// Decoding keeps the pixels as stored: an EXIF (or TIFF) orientation is not
// applied, as in COLMAP. The ingest stage turns such photos upright once
// (UprightFromStored) and every later stage and COLMAP read those copies.
#ifndef HEADFIT_RENDER_IMAGE_CODEC_H_
#define HEADFIT_RENDER_IMAGE_CODEC_H_

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace headfit {

// What a decode produces: 8-bit BGR (CV_8UC3, as cv::IMREAD_COLOR) or 8-bit
// grey (CV_8UC1, as cv::IMREAD_GRAYSCALE). Alpha is dropped, 16-bit samples
// keep their high byte, palettes and 1/2/4-bit grey are expanded.
enum class PixelFormat { kBgr, kGray };

struct DecodedImage {
  cv::Mat pixels;
  // What the decoder reported while decoding (libjpeg and libpng warnings),
  // caught in-process: nothing is printed.
  std::vector<std::string> warnings;
  // The first warning that says the data is damaged ("Corrupt JPEG data:
  // ...", "Premature end of JPEG file"): libjpeg decodes damaged data anyway,
  // filling in grey. Empty when there is none.
  std::string damage;
};

// Decodes a PNG, JPEG, PPM/PGM (P2, P3, P5, P6) or TIFF held in memory, found
// by its signature. Throws InputError naming `source` for data that is not
// one of these, cannot be decoded (truncated, corrupt, unsupported) or has
// more than `max_pixels` pixels (checked before any pixel is allocated).
constexpr long long kMaxDecodedPixels = 1LL << 29;
DecodedImage DecodeImage(std::string_view bytes, const std::string& source, PixelFormat format,
                         long long max_pixels = kMaxDecodedPixels);

// Reads and decodes a file; InputError naming the file when it is missing,
// unreadable, not a decodable image or damaged (`damage` above). Other
// decoder warnings are logged with --verbose.
cv::Mat ReadBgrImage(const std::filesystem::path& path);
cv::Mat ReadGrayImage(const std::filesystem::path& path);

// The upright image of pixels stored with EXIF / TIFF Orientation
// `orientation` (1..8, TIFF 6.0's meaning: where row 0 and column 0 of the
// stored pixels lie on the scene). 1 returns `stored` itself; 5..8 swap
// width and height. InputError for a value outside 1..8.
cv::Mat UprightFromStored(const cv::Mat& stored, int orientation);
// The inverse: the pixels as a file with `orientation` stores this upright
// image (what a phone writes). For tests and tools that make such files.
cv::Mat StoredFromUpright(const cv::Mat& upright, int orientation);

// kFast: zlib level 1, the SUB filter, run-length strategy (what cv::imwrite
// did by default; the stages' overlays, masks and report pictures). kSmall:
// level 9 with libpng's default filters and strategy (the sample photos).
// Either is deterministic: the same pixels give the same bytes with the same
// libpng and zlib.
enum class PngCompression { kFast, kSmall };

// PNG bytes of an 8-bit image with 1 (grey), 3 (BGR) or 4 (BGRA) channels;
// StageError for any other type.
std::string EncodePng(const cv::Mat& image, PngCompression compression);

// JPEG bytes (baseline, 4:4:4 chroma: no smeared colour lines) of an 8-bit image
// with 1 (grey) or 3 (BGR) channels; StageError for any other type or a
// quality outside 1..100. For what is drawn over photos (the stages'
// overlays): at 92 a 1024 x 768 overlay encodes in ~3 ms to ~100 kB, against
// ~30 ms and ~1.1 MB as a kFast PNG. Masks, heat maps and anything read
// back as data stay PNG (lossless).
constexpr int kOverlayJpegQuality = 92;
std::string EncodeJpeg(const cv::Mat& image, int quality = kOverlayJpegQuality);

// Encodes `image` by `path`'s extension, as PNG (.png, with `compression`)
// or JPEG (.jpg / .jpeg, at kOverlayJpegQuality), under a temporary name
// beside `path` and renames it, so that no half-written image is left;
// StageError "PATH: cannot write the image" (also for other extensions).
void WriteImageAtomic(const std::filesystem::path& path, const cv::Mat& image,
                      PngCompression compression = PngCompression::kFast);

}  // namespace headfit

#endif  // HEADFIT_RENDER_IMAGE_CODEC_H_
