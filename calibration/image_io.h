// Writing the images the stages produce (overlays, masks, report pictures).
#ifndef HEADFIT_CALIBRATION_IMAGE_IO_H_
#define HEADFIT_CALIBRATION_IMAGE_IO_H_

#include <filesystem>
#include <opencv2/core.hpp>

namespace headfit {

// Encodes `image` by the extension of `path` under a temporary name and
// renames it, so that no half-written image is left; StageError naming the
// file when OpenCV cannot write it.
void WriteImageAtomic(const std::filesystem::path& path, const cv::Mat& image);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_IMAGE_IO_H_
