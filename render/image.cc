#include "render/image.h"

#include <opencv2/core.hpp>

#include "render/image_codec.h"

namespace headfit {

void WritePng(const std::filesystem::path& path, const Image& image) {
  cv::Mat bgr(image.height, image.width, CV_8UC3);
  for (int y = 0; y < image.height; ++y) {
    uint8_t* out = bgr.ptr<uint8_t>(y);
    for (int x = 0; x < image.width; ++x, out += 3) {
      const uint8_t* rgb = image.At(x, y);
      out[0] = rgb[2];
      out[1] = rgb[1];
      out[2] = rgb[0];
    }
  }
  // Level 9 keeps the sample photos small.
  WriteImageAtomic(path, bgr, PngCompression::kSmall);
}

Image ReadImage(const std::filesystem::path& path) {
  const cv::Mat bgr = ReadBgrImage(path);
  Image image(bgr.cols, bgr.rows);
  for (int y = 0; y < bgr.rows; ++y) {
    const uint8_t* in = bgr.ptr<uint8_t>(y);
    for (int x = 0; x < bgr.cols; ++x, in += 3) {
      uint8_t* rgb = image.At(x, y);
      rgb[0] = in[2];
      rgb[1] = in[1];
      rgb[2] = in[0];
    }
  }
  return image;
}

}  // namespace headfit
