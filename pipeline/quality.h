// How well a finished workspace explains its photos, without ground truth:
// what `headfit eval WORK` (no --truth) writes and what `run` ends with.
//
// Per registered view, the fitted T(alpha), placed in the photos' world
// (PlaceFittedInPhotos), is projected through the view's camera:
//   - its landmark points against the photo's 2D landmarks (landmarks.json),
//     inner (iBUG 18-68) and jaw (1-17) apart, in pixels and as a fraction
//     of the photo's outer-eye-corner distance (iBUG 37-46), the measure of
//     face-alignment benchmarks; points the surface hides in that view are
//     left out;
//   - its silhouette against the photo's head mask (landmarks/silhouettes/),
//     as intersection over union.
// Figures are medians over views; the verdict grades them. Views whose
// landmarks are the neighbours' face-box guess (no face detected there), or
// whose detection the geometry did not support (reconstruct's guidance kept
// none of its points), are listed but left out of the landmark medians.
#ifndef HEADFIT_PIPELINE_QUALITY_H_
#define HEADFIT_PIPELINE_QUALITY_H_

#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>

#include "core/config.h"
#include "core/file_util.h"
#include "core/mesh.h"
#include "models/model.h"

namespace headfit {

struct QualityOptions {
  // Grades of the verdict: "good" when the inner landmarks' median is at
  // most good_inner_rel of the outer-eye distance and the silhouette IoU at
  // least good_iou; "poor" beyond poor_inner_rel or under poor_iou; "fair"
  // between. 0.035 is issue 24's target for real photos, the level of a
  // good 2D detector against human annotation.
  double good_inner_rel = 0.035;
  double poor_inner_rel = 0.08;
  double good_iou = 0.9;
  double poor_iou = 0.8;
  // A landmark counts as hidden when the surface in front of it is nearer
  // than its own depth by more than this fraction of that depth.
  double hidden_depth_rel = 0.01;
  void Check() const;
};

// The figures as JSON ({"views": [...], "inner_median_px", "inner_median_rel",
// "jaw_median_rel", "silhouette_iou_median", "verdict", "verdict_line", ...}).
// Throws StageError naming the missing stage output when the workspace has
// no fit, calibration or cameras.
Json EvaluateWithoutTruth(const std::filesystem::path& work_dir, const HeadModel& model,
                          const QualityOptions& options = {});

// T(alpha) (fit/fitted.obj, `fitted`) in the photos' world: moved onto C
// (`calibrated`, same vertices) by the least-squares similarity of all
// vertices, then by calibrate's world_from_model. The fit's frame is C's
// only up to its pose and the refinement's rounds (LAD: 5 mm and 3 %
// apart), while C is placed on the photos' data directly.
Vertices PlaceFittedInPhotos(const Mesh& fitted, const Mesh& calibrated,
                             const Eigen::Matrix4d& world_from_model);

// Leave one view out: calibrate and fit run again once per registered view,
// in scratch workspaces under WORK_DIR/eval_loo.tmp (removed afterwards),
// each without that view's 2D evidence (its landmarks and head outline; its
// SfM points and its share of the triangulated landmarks stay). Returns, per
// parameter, the spread (max - min over the folds and the full fit) and
// the largest, for "parameters stable to ...": a parameter that one photo
// decides is not pinned by the others. Costs a calibrate and a fit per view.
Json LeaveOneViewOut(const std::filesystem::path& work_dir, const Config& config);

// Adds the leave-one-view-out figures to `quality` (its verdict line too).
void AddStability(const Json& loo, Json* quality);

// The per-view table and the verdict line, for the console.
void PrintQuality(const Json& quality, std::ostream& out);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_QUALITY_H_
