// An 8-bit RGB image owned by the renderer, so public headers stay free of
// OpenCV; PNG reading and writing go through render/image_codec.h.
#ifndef HEADFIT_RENDER_IMAGE_H_
#define HEADFIT_RENDER_IMAGE_H_

#include <cstdint>
#include <filesystem>
#include <vector>

namespace headfit {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes (R, G, B) per pixel

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3, 0) {}
  uint8_t* At(int x, int y) { return &rgb[(static_cast<size_t>(y) * width + x) * 3]; }
  const uint8_t* At(int x, int y) const { return &rgb[(static_cast<size_t>(y) * width + x) * 3]; }
  bool Contains(int x, int y) const { return x >= 0 && y >= 0 && x < width && y < height; }
};

// Writes a PNG atomically. The encoder settings are fixed so that the same
// pixels always give the same bytes with the same libpng/zlib; StageError
// "PATH: cannot write the image".
void WritePng(const std::filesystem::path& path, const Image& image);
// Reads a PNG, JPEG, PPM or TIFF as RGB, pixels as stored (no EXIF
// rotation); throws InputError naming the file.
Image ReadImage(const std::filesystem::path& path);

}  // namespace headfit

#endif  // HEADFIT_RENDER_IMAGE_H_
