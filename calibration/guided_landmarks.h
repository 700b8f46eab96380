// Landmarks guided by the geometry: after the structure from motion, the
// triangulated 3D landmarks are projected into every registered view. Where
// the detector found no face, guessed one (the neighbours' face box, a
// profile), or its points disagree with the projection, the shape predictor
// runs again inside the face box the projection predicts (also for faces cut
// by the photo's edge), and only its points that agree with the projection
// are kept. Points no geometry supports are dropped, and so are the jaw's
// points on the far side of a turned head, which the detector puts on the
// visible outline instead.
#ifndef HEADFIT_CALIBRATION_GUIDED_LANDMARKS_H_
#define HEADFIT_CALIBRATION_GUIDED_LANDMARKS_H_

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/colmap_model.h"
#include "calibration/image_set.h"
#include "calibration/landmarks.h"
#include "core/options.h"

namespace headfit {

class Config;

struct GuidedLandmarksOptions {
  // Off: the detector's landmarks are used as found.
  bool enabled = true;
  // A view's detection disagrees with the geometry when the median distance
  // of its points to the projected landmarks exceeds this fraction of the
  // projected face's size (the larger side of the landmarks' box).
  double max_view_disagreement = 0.05;
  // A point further than this fraction of the face's size from its
  // projection is not supported by the geometry and is dropped.
  double max_point_disagreement = 0.03;
  // Projected landmarks a view needs before a face box is predicted in it.
  int min_projected = 20;
  // A jaw point (iBUG 1-17) is hidden when the camera sees it at more than
  // this angle from its outward direction (degrees): the outline points
  // (1 and 17) face sideways, so a frontal camera sees them at about 90.
  double max_jaw_view_angle_deg = 100.0;

  static const OptionSchema<GuidedLandmarksOptions>& Schema();  // section "reconstruct"
  void Check() const;
  static GuidedLandmarksOptions FromConfig(const Config& config);
};

struct GuidedView {
  std::string camera_name;  // the photo
  CameraIntrinsics intrinsics;
  Eigen::Matrix4d camera_from_world = Eigen::Matrix4d::Identity();
};

// What happened in one view.
struct GuidedViewReport {
  std::string name;
  // "kept" (the detection agrees), "redetected" (the predictor ran in the
  // predicted box and its agreeing points replace the detection), "dropped"
  // (nothing agrees: the view keeps no landmark), "skipped" (too few
  // landmarks project into it).
  std::string action;
  std::string detector;      // the detection's source before guidance
  double disagreement = -1;  // median point-to-projection distance / face size (-1: none)
  double disagreement_after = -1;
  int points_before = 0;
  int points_after = 0;
  int hidden_dropped = 0;  // jaw points on the far side
  int unsupported_dropped = 0;
};

// The jaw points (index = iBUG - 1 in 0..16) a camera at `camera_centre`
// cannot see, from the face's own frame in the triangulated landmarks; all
// false when the landmarks give no frame (eyes or chin missing).
std::array<bool, 17> HiddenJawPoints(const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d,
                                     const Eigen::Vector3d& camera_centre,
                                     double max_view_angle_deg);

// A face box [x, y, w, h] for the shape predictor around projected
// landmarks, with the box-to-landmarks relation measured on `detected`
// (views whose frontal detector gave both); a fixed relation otherwise.
std::array<double, 4> PredictFaceBox(const std::vector<std::optional<Eigen::Vector2d>>& projected,
                                     const std::map<std::string, ImageLandmarks>& detected);

// Guides `landmarks` (by photo name; changed in place) with the 3D landmarks
// (index = iBUG - 1, world frame of `views`). Photos are read from `images`
// only where the predictor runs again. With `overlay_dir`, each view where
// it ran gets <stem>.jpg: the projections (blue), the predicted box and the
// points kept (green). Returns one report per view.
std::vector<GuidedViewReport> GuideLandmarks(
    const ImageSet& images, const std::vector<GuidedView>& views,
    const std::vector<std::optional<Eigen::Vector3d>>& landmarks3d,
    const LandmarksOptions& detector, const GuidedLandmarksOptions& options,
    std::map<std::string, ImageLandmarks>* landmarks,
    const std::filesystem::path& overlay_dir = {});

nlohmann::json GuidedReportsToJson(const std::vector<GuidedViewReport>& reports);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_GUIDED_LANDMARKS_H_
