// Per-photo 2D landmarks, WORK/landmarks/landmarks.json (the landmarks
// stage's detections) and WORK/reconstruct/landmarks.json (those the
// geometry supports), format "headfit-image-landmarks/1": the value types,
// one image's entry as JSON, and one reader and writer of the file, so that
// the stages that write it and calibrate, the report and the
// leave-one-view-out figures that read it agree on one schema.
//
// In headfit_calibrate (the lowest calibration library) because calibrate's
// engine reads the file; calibration/landmarks.h (detection, annotations)
// includes this header.
//
// Coordinates are 0-based pixels (the centre of the top-left pixel is 0,0).
#ifndef HEADFIT_CALIBRATION_IMAGE_LANDMARKS_H_
#define HEADFIT_CALIBRATION_IMAGE_LANDMARKS_H_

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace headfit {

inline constexpr int kNumLandmarks = 68;

// One detected or annotated landmark.
struct Landmark2d {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // 0-based pixels
  double confidence = 1.0;                       // in [0, 1]
};

// A photo's 68 landmarks; a missing entry was not found (or not visible).
struct ImageLandmarks {
  std::vector<std::optional<Landmark2d>> points =
      std::vector<std::optional<Landmark2d>>(kNumLandmarks);
  std::string backend;  // "dlib", "file", "truth", ...
  // Face box [x, y, width, height] in pixels, when a detector found one.
  std::optional<std::array<double, 4>> face_box;
  // How the face was found ("frontal", "profile", "profile-flipped",
  // "neighbours", "annotation").
  std::string detector;
  // The head mask of the photo (landmarks.json "silhouette": a PNG path
  // relative to the landmarks stage folder), empty when none was made.
  std::string silhouette;

  int NumFound() const;
  bool Empty() const { return NumFound() == 0; }
};

// One image's entry of landmarks.json and back.
nlohmann::json LandmarksToJson(const ImageLandmarks& landmarks);
ImageLandmarks LandmarksFromJson(const nlohmann::json& json, const std::string& source);

// One photo of landmarks.json: its landmarks and the photo size the stage
// that wrote them saw (absent in files written by hand).
struct ImageLandmarksEntry {
  ImageLandmarks landmarks;
  std::optional<int> width;
  std::optional<int> height;
};

struct ImageLandmarksFile {
  std::string scheme = "ibug68";
  std::string coordinates = "0-based pixels";
  // Whether reconstruct's geometry chose the landmarks (reconstruct's file
  // only; the landmarks stage's has no such key).
  std::optional<bool> guided_by_geometry;
  std::map<std::string, ImageLandmarksEntry> images;  // by photo name

  // image name -> landmarks.
  std::map<std::string, ImageLandmarks> Landmarks() const;
};

// Format "headfit-image-landmarks/1", or the older "headfit-landmarks/1" with
// an "images" object (CheckImageLandmarksFormat). InputError naming the file,
// the image and the field.
ImageLandmarksFile ReadImageLandmarksFile(const std::filesystem::path& path);
void WriteImageLandmarksFile(const std::filesystem::path& path, const ImageLandmarksFile& file);

// ReadImageLandmarksFile(path).Landmarks().
std::map<std::string, ImageLandmarks> ReadLandmarksFile(const std::filesystem::path& path);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_IMAGE_LANDMARKS_H_
