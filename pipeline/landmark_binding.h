// Binds the 68 iBUG landmarks to a model's mesh without hand work: the
// neutral head O is rendered by headfit's own renderer from several views
// around the front, the landmark detector runs on every render, and each 2D
// point is carried back onto the surface through the renderer's face-id and
// barycentric buffers. The views' 3D points are combined robustly (views
// that disagree are dropped) and snapped onto the mesh as face + barycentric.
//
// The binding then says where *this detector* puts each landmark on this
// model, which is what calibrate and the fit compare with the detector's
// points on photos: a hand-made map that differs from the detector's notion
// of "the corner of the eye" builds that difference into C.
#ifndef HEADFIT_PIPELINE_LANDMARK_BINDING_H_
#define HEADFIT_PIPELINE_LANDMARK_BINDING_H_

#include <Eigen/Core>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calibration/landmarks.h"
#include "models/model.h"

namespace headfit {

struct LandmarkBindingOptions {
  // Views around the face direction (degrees): every yaw with every pitch.
  std::vector<double> yaw_deg = {-30.0, -15.0, 0.0, 15.0, 30.0};
  std::vector<double> pitch_deg = {-10.0, 0.0, 10.0};
  // Square render size in pixels, and the fraction of it the head spans.
  int image_size = 800;
  double fill = 0.7;
  // A view's point further than this fraction of the outer-eye distance from
  // the landmark's median over the views disagrees and is dropped.
  double max_disagreement = 0.06;
  // The jaw (iBUG 1-17) follows the outline, which moves with the view: it
  // is bound from the views within this yaw and pitch of the front only.
  double jaw_max_angle_deg = 0.0;
  // Mirror-average the binding when O is mirror-symmetric about the plane
  // through its centre across the model frame's lateral axis.
  bool symmetric = true;
  // When set, every render with the detector's points is written here as
  // <view>.png.
  std::filesystem::path overlay_dir;

  void Check() const;  // InputError naming the option
};

struct BoundLandmarkReport {
  int ibug = 0;
  int num_views = 0;      // views whose point was used
  int num_detected = 0;   // views where the detector placed it on the head
  double spread = 0;      // RMS distance of the used points, / outer-eye distance
  double mirror_gap = 0;  // symmetric only: |this - mirror(partner)|, / eye distance
  bool bound = false;
};

struct LandmarkBindingResult {
  LandmarkMap map;
  std::vector<BoundLandmarkReport> landmarks;  // iBUG 1..68
  std::vector<std::string> views;              // names of the rendered views
  std::vector<std::string> views_without_face;
  bool symmetric = false;
  double eye_distance = 0;  // model units, outer eye corners of the binding
  // Per render: median distance (pixels) of the bound inner points
  // (iBUG 18-68) projected into it from the detector's points there.
  std::map<std::string, double> inner_reprojection_px;

  nlohmann::json ToJson() const;
};

// Throws StageError when the detector finds no face in enough renders to
// bind the landmarks (an untextured or unusual model), naming them.
LandmarkBindingResult BindLandmarksByDetection(const HeadModel& model,
                                               const LandmarksOptions& detector,
                                               const LandmarkBindingOptions& options);

// Whether `vertices` are mirror-symmetric about the plane through their
// centroid with normal `lateral`: the mirrored vertices lie on the original
// ones within a small fraction of the extent.
bool IsMirrorSymmetric(const Vertices& vertices, const Eigen::Vector3d& lateral);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_LANDMARK_BINDING_H_
