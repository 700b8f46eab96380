// A reader for Truevision TGA images, the format of LAD's texture layers
// (OpenCV cannot decode TGA).
//
// Supported: image types 2 (uncompressed true-colour), 3 (uncompressed
// greyscale), 10 (run-length true-colour) and 11 (run-length greyscale), at
// 8 (grey), 24 (BGR) or 32 (BGRA) bits per pixel, any of the four origins.
// A colour map that a true-colour file carries anyway is skipped; colour-
// mapped images, 15/16-bit pixels and interleaved rows are refused. Run-
// length packets may cross row boundaries (common writers do). Bytes after
// the pixels (a TGA 2.0 extension area and footer) are ignored.
//
// A 32-bit file's fourth byte is returned as alpha even when the descriptor
// declares no alpha bits: LAD's head_color.tga does exactly that and its
// alpha is the layer's coverage, as the viewer reads it.
#ifndef HEADFIT_RENDER_TGA_H_
#define HEADFIT_RENDER_TGA_H_

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace headfit {

struct TgaImage {
  int width = 0;
  int height = 0;
  // 1 (grey), 3 (R, G, B) or 4 (R, G, B, A).
  int channels = 0;
  // Rows from the TOP of the picture down, pixels left to right, whatever
  // the file's origin; `channels` bytes per pixel in the order above.
  std::vector<uint8_t> pixels;

  uint8_t At(int x, int y, int channel) const {
    return pixels[(static_cast<size_t>(y) * width + x) * channels + channel];
  }
};

// Largest width or height accepted (LAD's layers are 512 x 512).
inline constexpr int kMaxTgaSide = 16384;

// Throws InputError naming the file (and the byte offset) for an unreadable
// file, a bad or unsupported header, or pixel data that is cut short.
TgaImage ReadTga(const std::filesystem::path& path);
// Same, from bytes already in memory (`source` names them in errors).
TgaImage ParseTga(const std::string& bytes, const std::string& source);

}  // namespace headfit

#endif  // HEADFIT_RENDER_TGA_H_
