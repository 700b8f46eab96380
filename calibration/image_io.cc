#include "calibration/image_io.h"

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {

void WriteImageAtomic(const std::filesystem::path& path, const cv::Mat& image) {
  AtomicFile file(path);
  if (!cv::imwrite(file.temp_path().string(), image)) {
    throw StageError(path.string() + ": cannot write the image");
  }
  file.Commit();
}

}  // namespace headfit
