#include "calibration/landmark_detector.h"

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <string>
#include <vector>

#include "core/error.h"

namespace headfit {

namespace {

// A detector score (SVM margin, about -1..3) mapped to a confidence in (0, 1).
double ScoreToConfidence(double score) { return 0.5 + 0.5 * std::tanh(score); }

// The confidence given to landmarks found in a profile-cascade box: the
// frontal-trained predictor is less reliable there.
constexpr double kProfileConfidence = 0.4;

}  // namespace

struct FaceLandmarkDetector::Impl {
  LandmarksOptions options;
  dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();
  dlib::shape_predictor predictor;
  cv::CascadeClassifier profile;
  bool has_profile = false;

  // Grey copy scaled so that its shorter side is within the option limits.
  cv::Mat Prepare(const cv::Mat& image, double* scale) const {
    cv::Mat grey;
    if (image.channels() == 3) {
      cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
    } else if (image.channels() == 4) {
      cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
    } else {
      grey = image.clone();
    }
    if (grey.depth() != CV_8U) {
      throw InputError("landmark detection needs an 8-bit photo");
    }
    const int shorter = std::min(grey.cols, grey.rows);
    *scale = 1.0;
    if (shorter < options.detect_min_side_px) {
      *scale = static_cast<double>(options.detect_min_side_px) / shorter;
    } else if (shorter > options.detect_max_side_px) {
      *scale = static_cast<double>(options.detect_max_side_px) / shorter;
    }
    if (*scale != 1.0) {
      cv::resize(grey, grey, cv::Size(), *scale, *scale,
                 *scale > 1 ? cv::INTER_CUBIC : cv::INTER_AREA);
    }
    if (!grey.isContinuous()) grey = grey.clone();
    return grey;
  }

  ImageLandmarks Predict(const cv::Mat& grey, double scale, const dlib::rectangle& box,
                         double confidence, const std::string& how) {
    dlib::cv_image<unsigned char> view(grey);
    const dlib::full_object_detection shape = predictor(view, box);
    ImageLandmarks result;
    result.backend = "dlib";
    result.detector = how;
    result.face_box = std::array<double, 4>{box.left() / scale, box.top() / scale,
                                            box.width() / scale, box.height() / scale};
    const int n = std::min<int>(shape.num_parts(), kNumLandmarks);
    for (int i = 0; i < n; ++i) {
      const dlib::point p = shape.part(i);
      if (p == dlib::OBJECT_PART_NOT_PRESENT) continue;
      // Points the predictor puts outside the photo are guesses, not finds.
      if (p.x() < 0 || p.y() < 0 || p.x() >= grey.cols || p.y() >= grey.rows) continue;
      result.points[i] = Landmark2d{{p.x() / scale, p.y() / scale}, confidence};
    }
    return result;
  }
};

FaceLandmarkDetector::FaceLandmarkDetector(const LandmarksOptions& options)
    : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  if (!std::filesystem::is_regular_file(options.dlib_model)) {
    throw InputError("landmarks.dlib_model: '" + options.dlib_model +
                     "' not found (install the Debian package libdlib-data, or set the "
                     "option to shape_predictor_68_face_landmarks.dat)");
  }
  try {
    dlib::deserialize(options.dlib_model) >> impl_->predictor;
  } catch (const std::exception& error) {
    throw InputError("landmarks.dlib_model: cannot read '" + options.dlib_model +
                     "' (a compressed .bz2 must be decompressed first): " + error.what());
  }
  if (options.profile_fallback) {
    if (!std::filesystem::is_regular_file(options.profile_cascade) ||
        !impl_->profile.load(options.profile_cascade)) {
      throw InputError("landmarks.profile_cascade: cannot load '" + options.profile_cascade +
                       "' (install the Debian package opencv-data, or set "
                       "landmarks.profile_fallback to false)");
    }
    impl_->has_profile = true;
  }
}

FaceLandmarkDetector::~FaceLandmarkDetector() = default;

ImageLandmarks FaceLandmarkDetector::Detect(const cv::Mat& image) {
  double scale = 1;
  const cv::Mat grey = impl_->Prepare(image, &scale);
  dlib::cv_image<unsigned char> view(grey);
  std::vector<dlib::rect_detection> detections;
  impl_->detector(view, detections, impl_->options.dlib_adjust_threshold);
  if (!detections.empty()) {
    const auto best = std::max_element(detections.begin(), detections.end());
    return impl_->Predict(grey, scale, best->rect, ScoreToConfidence(best->detection_confidence),
                          "frontal");
  }
  if (!impl_->has_profile) return ImageLandmarks{};
  // The cascade finds faces turned one way; the mirror image finds the other.
  const int min_size = std::max(24, std::min(grey.cols, grey.rows) / 8);
  for (const bool flipped : {false, true}) {
    cv::Mat input = grey;
    if (flipped) cv::flip(grey, input, 1);
    std::vector<cv::Rect> boxes;
    impl_->profile.detectMultiScale(input, boxes, 1.1, 4, 0, cv::Size(min_size, min_size));
    if (boxes.empty()) continue;
    cv::Rect box =
        *std::max_element(boxes.begin(), boxes.end(),
                          [](const cv::Rect& a, const cv::Rect& b) { return a.area() < b.area(); });
    if (flipped) box.x = grey.cols - box.x - box.width;
    return impl_->Predict(
        grey, scale, dlib::rectangle(box.x, box.y, box.x + box.width - 1, box.y + box.height - 1),
        kProfileConfidence, flipped ? "profile-flipped" : "profile");
  }
  return ImageLandmarks{};
}

ImageLandmarks FaceLandmarkDetector::DetectInBox(const cv::Mat& image,
                                                 const std::array<double, 4>& box,
                                                 double confidence,
                                                 const std::string& detector) {
  double scale = 1;
  const cv::Mat grey = impl_->Prepare(image, &scale);
  const dlib::rectangle rect(std::lround(box[0] * scale), std::lround(box[1] * scale),
                             std::lround((box[0] + box[2]) * scale) - 1,
                             std::lround((box[1] + box[3]) * scale) - 1);
  return impl_->Predict(grey, scale, rect, confidence, detector);
}

void DrawLandmarksOverlay(cv::Mat& image, const ImageLandmarks& landmarks,
                          double point_radius_fraction) {
  double size = std::min(image.cols, image.rows) * 0.3;
  if (landmarks.face_box) {
    const auto& box = *landmarks.face_box;
    size = std::max(box[2], box[3]);
    cv::rectangle(image,
                  cv::Rect(cv::Point(std::lround(box[0]), std::lround(box[1])),
                           cv::Size(std::lround(box[2]), std::lround(box[3]))),
                  cv::Scalar(255, 160, 0), std::max(1, static_cast<int>(size / 150)));
  }
  const int radius = std::max(1, static_cast<int>(std::lround(size * point_radius_fraction)));
  for (int i = 0; i < kNumLandmarks; ++i) {
    const auto& point = landmarks.points[i];
    if (!point) continue;
    // Green for confident points, red for doubtful ones.
    const double c = std::clamp(point->confidence, 0.0, 1.0);
    const cv::Scalar colour(0, 255 * c, 255 * (1 - c));
    cv::circle(image, cv::Point(std::lround(point->xy.x()), std::lround(point->xy.y())), radius,
               colour, cv::FILLED, cv::LINE_AA);
  }
}

}  // namespace headfit
