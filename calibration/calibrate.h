// The calibrate stage's engine: deforms the base model O into the calibrated
// model C that matches the photos. Model-free: C is O's mesh moved vertex by
// vertex (rigid similarity, then non-rigid ICP), never the parametric model
// evaluated at some alpha; the fit stage finds alpha afterwards.
//
// Inputs come from the reconstruct/landmarks stages' files (readers below):
// cameras, the SfM point cloud, triangulated 3D landmarks and per-view 2D
// landmarks. C keeps O's vertex order and faces and lives in O's frame.
#ifndef HEADFIT_CALIBRATION_CALIBRATE_H_
#define HEADFIT_CALIBRATION_CALIBRATE_H_

#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/nonrigid.h"
#include "calibration/reconstruct_files.h"
#include "calibration/rigid_alignment.h"
#include "calibration/silhouette.h"
#include "calibration/view.h"
#include "core/mesh.h"
#include "models/model.h"

namespace headfit {

class Config;

constexpr int kNumIbugLandmarks = 68;

struct CalibrationInput {
  Mesh base;                 // O, model frame
  LandmarkMap landmark_map;  // iBUG 1..68 -> O
  double model_height = 0;   // 0: from O's bounding box
  // Triangulated landmarks (index = iBUG - 1), world frame.
  std::vector<std::optional<Eigen::Vector3d>> landmarks3d;
  Eigen::Matrix3Xd points;  // SfM points, world frame
  std::vector<CalibrationView> views;
  bool metric = false;  // world units are millimetres
  double model_meters_per_unit = 0.001;
  // The landmarks' noise measured on them as detected, before reconstruct's
  // guidance kept those that agree with the geometry (the agreement of a
  // selection overstates its precision); the trust uses the larger of it
  // and the median over `views`. nullopt: `views` alone.
  std::optional<double> detected_landmark_noise_px;
};

struct CalibrateOptions {
  // With a metric reconstruction, hold the similarity's scale at the unit
  // ratio (the non-rigid step then absorbs the head's real size).
  bool keep_metric_scale = true;
  // Fewer triangulated landmarks with a model binding than this is an error.
  int min_landmarks = 6;
  // Fewer SfM points near the head than this: the point term is dropped and
  // only the stiffest non-rigid level runs (landmarks alone cannot carry a
  // soft deformation).
  int min_points = 150;
  // SfM points further than this fraction of the head height from the
  // rigidly aligned O are discarded before ICP (background, shoulders).
  double head_gate_fraction = 0.15;
  // Weight of the jaw-contour landmarks (iBUG 1..17): on a turned head they
  // follow the silhouette, not fixed surface points.
  double contour_landmark_weight = 0.3;
  // 2D landmarks further than this (pixels) from the rigidly aligned model's
  // projection are treated as detector failures and ignored.
  double max_landmark_error_px = 40.0;
  // The landmark terms of the non-rigid step (the 2D landmark rays and the
  // triangulated 3D landmarks) are weighted by the landmarks' trust
  // exp(-(e / landmark_noise_px)^2), e = their median multi-view
  // reprojection error (MedianLandmarkObservationErrorPx): nonrigid.ray_weight
  // and nonrigid.landmark_weight are multiplied by it. Exact landmarks
  // (~0.4 px) pin C hard; a detector's (2-5 px) not at all: its errors are
  // biased alike in every view, so its rays and the 3D points triangulated
  // from them would build the bias into C. 0 = off: the weights as given.
  double landmark_noise_px = 0.7;
  // Which similarity places C in the model frame: "procrustes" (the one that
  // best maps O onto the deformed mesh, so C differs from O as little as
  // possible: the natural "same frame as O") or "data" (the rigid alignment
  // found from the landmarks and ICP).
  std::string frame = "procrustes";
  // Skip the non-rigid step entirely (C = rigidly aligned O), for debugging.
  bool rigid_only = false;

  RobustSimilarityOptions landmark_alignment;
  IcpOptions icp;
  NonrigidOptions nonrigid;
  // Rim matching of the silhouette term (its weight: nonrigid.silhouette_weight).
  SilhouetteOptions silhouette;

  static const OptionSchema<CalibrateOptions>& Schema();
  void Check() const;
  static CalibrateOptions FromConfig(const Config& config);
};

struct ViewReprojection {
  std::string name;
  int num_landmarks = 0;
  double rms_px = 0;  // C's landmarks against the 2D observations
  double max_px = 0;
  double rigid_rms_px = 0;  // the rigidly aligned O, for comparison
};

struct CalibrationResult {
  Mesh calibrated;                   // C in the model frame, O's vertex order and faces
  Similarity world_from_model;       // C's placement (see options.frame)
  Similarity data_world_from_model;  // the rigid step's alignment of O
  // Per vertex of C: distance to the nearest used SfM point (model units).
  Eigen::VectorXd distance_to_data;
  std::vector<ViewReprojection> reprojection;
  std::vector<std::string> warnings;
  nlohmann::json diagnostics = nlohmann::json::object();
};

// Throws StageError when the data cannot support a calibration (too few
// triangulated landmarks, no registered view, inconsistent landmarks).
CalibrationResult Calibrate(const CalibrationInput& input, const CalibrateOptions& options);

// The point of a mesh with `faces` that a landmark binding names (a vertex,
// or barycentric weights on a face), as the registration's data terms take it.
BoundPoint BoundPointOf(const LandmarkBinding& binding, const Faces& faces);

// ---- readers of the upstream stages' files (InputError naming the file) ----

// Vertex x, y, z of an ASCII or binary (little/big endian) PLY.
Eigen::Matrix3Xd ReadPlyPoints(const std::filesystem::path& path);

// cameras.json (+ landmarks.json, optional: empty path) -> views, in the
// order of cameras.json. `metric` is set from cameras.json's "scale".
std::vector<CalibrationView> ReadViews(const std::filesystem::path& cameras_json,
                                       const std::filesystem::path& landmarks_json, bool* metric);

// The landmarks' noise in pixels: the median distance between a 2D
// observation and the projection of its triangulated landmark, over the
// landmarks seen in two or more registered views. Observations further than
// `max_error_px` are detector failures the rays leave out, so they are left
// out here too. nullopt when no landmark qualifies. Index of `landmarks3d` =
// iBUG - 1, as in ReadLandmarks3d.
// Not reconstruct's MedianLandmarkTriangulationErrorPx (one RMS per landmark,
// over the views its robust triangulation kept): calibrate weighs every
// landmark ray, so it counts every observation, those the triangulation
// rejected included, against the landmarks it is given.
std::optional<double> MedianLandmarkObservationErrorPx(
    const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d,
    const std::vector<CalibrationView>& views, double max_error_px);

// The weight the registration gives the landmark terms:
// exp(-(e / options.landmark_noise_px)^2), e = MedianLandmarkObservationErrorPx
// (with options.max_landmark_error_px); 1 when landmark_noise_px is 0 or no
// landmark is seen in two views.
double LandmarkTrust(const CalibrationInput& input, const CalibrateOptions& options);

// landmarks3d.json's positions (ReadLandmarks3dFile(path).Positions()): 68
// entries (index = iBUG - 1), nullopt where missing.
std::vector<std::optional<Eigen::Vector3d>> ReadLandmarks3d(const std::filesystem::path& path);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_CALIBRATE_H_
