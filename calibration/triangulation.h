// Multi-view triangulation of one point (a landmark) from calibrated views:
// DLT on pairs inside a consensus loop, DLT on the consensus set, then Ceres
// refinement of the reprojection error with a robust loss, and rejection of
// the observations whose reprojection error stays above a threshold.
#ifndef HEADFIT_CALIBRATION_TRIANGULATION_H_
#define HEADFIT_CALIBRATION_TRIANGULATION_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "calibration/colmap_model.h"
#include "core/options.h"

namespace headfit {

class Config;

struct TriangulationView {
  CameraIntrinsics intrinsics;
  Eigen::Matrix4d camera_from_world = Eigen::Matrix4d::Identity();
};

struct PointObservation {
  int view = 0;                                     // index into the views
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // 0-based pixels
  double weight = 1.0;                              // e.g. detector confidence
};

struct TriangulationOptions {
  // Observations reprojecting further than this (pixels) are outliers.
  double max_reprojection_error_px = 8.0;
  // Scale of the Cauchy loss in the refinement (pixels).
  double robust_loss_scale_px = 2.0;
  // Observations less confident than this are not used (e.g. landmarks
  // from a face box guessed from neighbouring views, confidence 0.25).
  double min_confidence = 0.3;
  // A point needs this many inlier views.
  int min_views = 2;
  // Largest angle (degrees) between inlier rays must reach this: smaller
  // baselines give depth that is mostly noise.
  double min_triangulation_angle_deg = 2.0;

  static const OptionSchema<TriangulationOptions>& Schema();  // section "reconstruct"
  void Check() const;
};

struct TriangulatedPoint {
  std::optional<Eigen::Vector3d> xyz;    // missing: not triangulated
  double rms_reprojection_error_px = 0;  // over the inliers
  std::vector<int> inlier_views;         // view indices
  std::vector<int> outlier_views;
  std::string failure;  // why xyz is missing
};

// Linear (DLT) triangulation from >= 2 observations; nullopt if degenerate.
std::optional<Eigen::Vector3d> TriangulateDlt(const std::vector<TriangulationView>& views,
                                              const std::vector<PointObservation>& observations);

// The full robust triangulation.
TriangulatedPoint TriangulateRobust(const std::vector<TriangulationView>& views,
                                    const std::vector<PointObservation>& observations,
                                    const TriangulationOptions& options);

// Reprojection error in pixels (infinity behind the camera).
double ReprojectionError(const TriangulationView& view, const Eigen::Vector3d& point,
                         const Eigen::Vector2d& pixel);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_TRIANGULATION_H_
