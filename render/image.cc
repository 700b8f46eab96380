#include "render/image.h"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {

void WritePng(const std::filesystem::path& path, const Image& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  AtomicFile file(path);
  // Level 9 keeps the sample photos small; the default strategy is
  // deterministic for a given zlib.
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 9};
  if (!cv::imwrite(file.temp_path().string(), bgr, params)) {
    throw StageError(path.string() + ": cannot write PNG");
  }
  file.Commit();
}

Image ReadImage(const std::filesystem::path& path) {
  const cv::Mat bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw InputError(path.string() + ": cannot read as an image");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  Image image(rgb.cols, rgb.rows);
  for (int y = 0; y < rgb.rows; ++y) {
    std::copy(rgb.ptr<uint8_t>(y), rgb.ptr<uint8_t>(y) + rgb.cols * 3, image.At(0, y));
  }
  return image;
}

}  // namespace headfit
