// Automatic 68-point landmarks: dlib's HOG face detector and shape predictor
// (Debian libdlib-dev / libdlib-data), with OpenCV's profile cascade as the
// fallback for turned heads that the frontal detector misses. dlib stays
// behind this header (it is slow to compile and heavy to include).
#ifndef HEADFIT_CALIBRATION_LANDMARK_DETECTOR_H_
#define HEADFIT_CALIBRATION_LANDMARK_DETECTOR_H_

#include <array>
#include <memory>
#include <string>
#include <opencv2/core.hpp>

#include "calibration/landmarks.h"

namespace headfit {

class FaceLandmarkDetector {
 public:
  // Loads the shape predictor (and the profile cascade when enabled); throws
  // InputError naming the file and the Debian package when one is missing.
  explicit FaceLandmarkDetector(const LandmarksOptions& options);
  ~FaceLandmarkDetector();
  FaceLandmarkDetector(const FaceLandmarkDetector&) = delete;
  FaceLandmarkDetector& operator=(const FaceLandmarkDetector&) = delete;

  // Finds the most confident face in a BGR or grey 8-bit photo and its 68
  // landmarks; the result is Empty() when no detector finds a face.
  ImageLandmarks Detect(const cv::Mat& image);
  // The 68 landmarks inside a given face box [x, y, w, h] (for a box predicted
  // from other views or from the geometry; it may reach past the photo's
  // edge); `confidence` is given to every point, `detector` names the source.
  ImageLandmarks DetectInBox(const cv::Mat& image, const std::array<double, 4>& box,
                             double confidence, const std::string& detector = "neighbours");

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Draws the found landmarks (and the face box) over a BGR photo.
void DrawLandmarksOverlay(cv::Mat& image, const ImageLandmarks& landmarks,
                          double point_radius_fraction);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_LANDMARK_DETECTOR_H_
