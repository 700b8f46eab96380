// The work of the `reconstruct` stage, independent of the pipeline runner:
// COLMAP SfM (or triangulation with known poses) on the photos, the 3D
// landmarks, and the metric scale. Writes cameras.json, points.ply,
// landmarks3d.json and landmarks.json (the 2D landmarks after guidance by
// the geometry, which calibrate uses) into the output folder, COLMAP's
// files under colmap/.
#ifndef HEADFIT_CALIBRATION_RECONSTRUCTION_H_
#define HEADFIT_CALIBRATION_RECONSTRUCTION_H_

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calibration/feature_matching.h"
#include "calibration/guided_landmarks.h"
#include "calibration/image_set.h"
#include "calibration/landmarks.h"
#include "calibration/metric_scale.h"
#include "calibration/reconstruct_files.h"
#include "calibration/triangulation.h"
#include "core/options.h"

namespace headfit {

class Config;

struct ReconstructOptions {
  // Path or name (looked up on PATH) of the COLMAP executable.
  std::string colmap = "colmap";
  // "face-capture" (settings that register close-up face photos) or
  // "default" (COLMAP's own defaults).
  std::string preset = "face-capture";
  // COLMAP camera model: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV.
  std::string camera_model = "SIMPLE_RADIAL";
  // "auto": one shared camera when PhotosShareOneCamera (same size, same
  // EXIF camera and focal length), one per photo otherwise, and the other
  // choice once when not every photo registers; "true" / "false" force it.
  std::string single_camera = "auto";
  // Known-rig mode when images.json gives every photo's intrinsics and pose.
  bool use_known_poses = true;
  // Restrict features to a dilated hull of the landmarks.
  bool use_masks = true;
  // Mask growth beyond the landmark hull, as a fraction of the hull's size.
  double mask_dilation = 0.6;
  // COLMAP SiftExtraction.max_image_size and max_num_features.
  int max_image_size = 3200;
  int max_num_features = 8192;
  // COLMAP threads (-1: all cores).
  int num_threads = -1;
  // COLMAP --random_seed, for repeatable runs.
  int random_seed = 0;
  // Fewer registered photos than this is an error.
  int min_registered = 3;
  // With this many photos or fewer, points seen in only two of them are
  // triangulated too (COLMAP's Mapper.tri_ignore_two_view_tracks 0): a ring
  // of 6 leaves the face with ~350 points otherwise. With more photos they
  // only add noise. 0 = never.
  int two_view_tracks_max_photos = 8;
  // Structure from motion: when the first model's triangulated landmarks
  // reproject to a median of at most this many pixels, the landmarks are
  // added to COLMAP's database as tracks (the views where they triangulated,
  // landmarks up to twice this error) and the mapper runs again; its poses
  // replace the first when it registers as many photos. Face skin gives few
  // SIFT matches between views far apart; accurate landmarks pin the poses
  // (6 views: camera centres 0.45 % -> 0.20 % of their distance off). 0 = off.
  double landmark_tracks_max_error_px = 1.0;
  // Who matches the features: "headfit" (exact nearest neighbours and
  // OpenCV's RANSAC, feature_matching.h, after COLMAP's SIFT extraction split
  // over one-thread processes: the same photos give the same reconstruction)
  // or "colmap" (its exhaustive_matcher, with guided matching under
  // face-capture; not repeatable run to run).
  std::string matcher = "headfit";
  FeatureMatchingOptions matching;
  // Extra COLMAP options "Section.key=value" per command; they override the
  // preset and the options above.
  std::vector<std::string> feature_extractor_args;
  std::vector<std::string> matcher_args;
  std::vector<std::string> mapper_args;
  TriangulationOptions triangulation;
  ScaleOptions scale;
  // Landmarks guided by the geometry, and the detector they run again.
  GuidedLandmarksOptions guided;
  LandmarksOptions detector;

  static const OptionSchema<ReconstructOptions>& Schema();
  void Check() const;
  static ReconstructOptions FromConfig(const Config& config);
};

// Runs everything; returns a summary for the manifest (timings, counts).
// Throws StageError when COLMAP is missing or fails or too few photos
// register (naming them), InputError for unusable input.
nlohmann::json Reconstruct(const ImageSet& images,
                           const std::map<std::string, ImageLandmarks>& landmarks,
                           const ReconstructOptions& options, const std::filesystem::path& out_dir);

// A registered camera of cameras.json (headfit pixel convention).
struct RegisteredCamera {
  CameraIntrinsics intrinsics;
  Eigen::Matrix4d camera_from_world = Eigen::Matrix4d::Identity();
};
// The registered images of cameras.json (calibration/reconstruct_files.h)
// by name, as the projection code here takes them.
std::map<std::string, RegisteredCamera> RegisteredCameras(const CamerasFile& file);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_RECONSTRUCTION_H_
