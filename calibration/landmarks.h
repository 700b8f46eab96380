// 68-point iBUG landmarks per photo: the value type, the annotation readers
// (iBUG .pts, headfit JSON, synth's truth.json) and the landmarks.json format
// the `landmarks` stage writes and later stages read.
//
// Coordinates are 0-based pixels (the centre of the top-left pixel is 0,0).
// iBUG .pts files (300-W) are 1-based and are converted on reading.
#ifndef HEADFIT_CALIBRATION_LANDMARKS_H_
#define HEADFIT_CALIBRATION_LANDMARKS_H_

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/image_landmarks.h"
#include "core/options.h"

namespace headfit {

class Config;

// Reads an iBUG .pts file (version 1, n_points 68, `{ ... }`), converting
// from 1-based to 0-based. Throws InputError naming the file and line.
ImageLandmarks ReadPtsFile(const std::filesystem::path& path);
// Writes an iBUG .pts file (1-based); missing points are an InputError.
void WritePtsFile(const std::filesystem::path& path, const ImageLandmarks& landmarks);

// headfit JSON: {"landmarks": 68 x ([x, y] | [x, y, confidence] | null)},
// 0-based. Throws InputError naming the file.
ImageLandmarks ReadLandmarksJsonFile(const std::filesystem::path& path);

// synth's truth.json: {"views": {name: {"landmarks": 68 x [x, y, visible]}}}.
// Invisible points become missing.
std::map<std::string, ImageLandmarks> ReadTruthLandmarks(const std::filesystem::path& path);

// The annotation file beside a photo ("<stem>.pts" or "<stem>.landmarks.json"),
// if there is one.
std::optional<std::filesystem::path> FindAnnotationFile(const std::filesystem::path& photo);
// Reads an annotation file by its extension (.pts or .json).
ImageLandmarks ReadAnnotationFile(const std::filesystem::path& path);

// Mean point distance between two landmark sets over the points both have,
// divided by the outer-eye-corner distance of `reference` (points 37 and 46,
// 1-based). Throws InputError if those corners or all common points are
// missing.
double NormalizedMeanError(const ImageLandmarks& estimate, const ImageLandmarks& reference);

// Options of the `landmarks` stage (config section "landmarks").
struct LandmarksOptions {
  // "auto" (annotation beside a photo when present, else dlib), "dlib",
  // "file" (annotation required) or "truth" (synth's truth.json).
  std::string backend = "auto";
  // dlib's 68-point shape predictor (Debian libdlib-data).
  std::string dlib_model = "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";
  // Photos are scaled up for detection until the shorter side has this many
  // pixels: dlib's frontal detector misses faces under about 80 px.
  int detect_min_side_px = 480;
  // Photos are scaled down for detection above this shorter side (speed).
  int detect_max_side_px = 1200;
  // dlib detector threshold adjustment (lower finds more, less certain faces).
  double dlib_adjust_threshold = 0.0;
  // Try OpenCV's profile cascade (and its mirror) when dlib finds no face.
  bool profile_fallback = true;
  // The profile cascade (Debian opencv-data).
  std::string profile_cascade = "/usr/share/opencv4/haarcascades/haarcascade_profileface.xml";
  // When no detector finds the face, predict its box from the neighbouring
  // views (in name order) that were solved.
  bool neighbour_fallback = true;
  // Fewer images with landmarks than this is an error.
  int min_images_with_face = 1;
  // Radius of the overlay points as a fraction of the face box size.
  double overlay_point_radius = 0.012;

  static const OptionSchema<LandmarksOptions>& Schema();
  void Check() const;
  static LandmarksOptions FromConfig(const Config& config);
};

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_LANDMARKS_H_
