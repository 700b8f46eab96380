#include "fitting/fit_options.h"

#include <cmath>

#include "core/error.h"
#include "fitting/region_weights.h"

namespace headfit {

const OptionSchema<FitOptions>& FitOptions::Schema() {
  using O = FitOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("fit")
          .Text("solver", &O::solver, {"ceres", "irls", "gd"},
                "IRLS with bounded Ceres inner solves, IRLS with an active-set inner solve, "
                "or projected gradient descent (the original method's baseline).")
          .Text("phi", &O::phi, {"count", "none", "jacobian"},
                "phi_i: 1 / (number of parameters moving vertex i), 1, or the inverse Jacobian "
                "row norm (median 1).")
          .Number("phi_threshold", &O::phi_threshold, Range::RightOpen(0, 1),
                  "A parameter moves a vertex when its full-range displacement exceeds this "
                  "fraction of the base mesh's bounding-box diagonal.")
          .Flag("use_importance", &O::use_importance,
                "nu_i from the model's importance data; false: uniform.")
          .NumberMap("region_weights", &O::region_weights, RegionNames(), 1.0, Range::AtLeast(0),
                     "Factors on nu_i per face region, from the model's 68 landmarks (jaw "
                     "1-17, brows 18-27, nose 28-36, eyes 37-48, mouth 49-68; back: behind the "
                     "plane through 1 and 17). They multiply the importance; 0 leaves a region "
                     "out. E.g. --set fit.region_weights.nose=3.0")
          .Number("region_radius", &O::region_radius, Range::RightOpen(0, 1),
                  "Full region weight within this fraction of the head height of a region's "
                  "landmarks ...")
          .Number("region_falloff", &O::region_falloff, Range::RightOpen(0, 1),
                  "... then a smooth fade to 1 over this further fraction.")
          .Number("tangential_weight", &O::tangential_weight, Range::Closed(0, 1),
                  "Weight of a residual's component along the surface away from the landmarks "
                  "(a second pass after the Euclidean fit): C's vertices are placed across the "
                  "surface by the photos but along it only near the landmarks. 1 = the plain "
                  "Euclidean loss.")
          .Number("tangential_radius", &O::tangential_radius, Range::Open(0, 1),
                  "Within this fraction of the head height of a landmark the along-surface "
                  "component counts fully.")
          .Number("landmark_share", &O::landmark_share, Range::Closed(0, 1e6),
                  "Weight of the model's landmark points, together, as a multiple of the total "
                  "vertex weight: calibration pins C best there. 0 = no landmark term.")
          .Number("landmark_reprojection_px", &O::landmark_reprojection_px, Range::Above(0),
                  "A landmark's share is scaled by exp(-(e / this)^2), e = the larger of its "
                  "multi-view reprojection error and the median: a detector's bias is not "
                  "fitted instead of C's surface.")
          .Flag("estimate_pose", &O::estimate_pose,
                "Estimate C's rotation and translation with alpha: C is placed in O's frame "
                "only by a similarity.")
          .Flag("estimate_scale", &O::estimate_scale,
                "With estimate_pose, also a uniform scale: a reconstruction without a metric "
                "scale cannot fix the size.")
          .Number("max_iterations", &O::max_iterations, Range::AtLeast(1),
                  "Outer iterations of ceres/irls (one linearisation and bounded solve each).")
          .Number("function_tolerance", &O::function_tolerance, Range::AtLeast(0),
                  "ceres/irls stop when the relative loss decrease falls below this ...")
          .Number("parameter_tolerance", &O::parameter_tolerance, Range::AtLeast(0),
                  "... and the largest parameter change below this.")
          .Number("irls_delta", &O::irls_delta, Range::Open(0, 1),
                  "Floor of |r_i| in the IRLS weights, fraction of the bounding-box diagonal; "
                  "larger floors are faster but stall at kinks of the loss.")
          .Number("gd_max_iterations", &O::gd_max_iterations, Range::AtLeast(1),
                  "gd: iteration limit.")
          .Number("gd_function_tolerance", &O::gd_function_tolerance, Range::AtLeast(0),
                  "gd: stop when the relative decrease stays below this for 20 iterations.")
          .Number("blackbox_probe_step", &O::blackbox_probe_step, Range::LeftOpen(0, 0.5),
                  "Black box: forward-difference step in alpha of the K+1 probes.")
          .Number("blackbox_inner_iterations", &O::blackbox_inner_iterations, Range::AtLeast(1),
                  "Black box: IRLS iterations on the linearisation per real model call.")
          .Number("blackbox_max_evaluations", &O::blackbox_max_evaluations, Range::AtLeast(2),
                  "Black box: maximum number of generator calls.")
          .Number("duplicate_cosine", &O::duplicate_cosine, Range::LeftOpen(0, 1),
                  "Identifiability: weighted target columns with |cosine| above this are "
                  "flagged near-duplicate.")
          .Number("bound_tolerance", &O::bound_tolerance, Range::RightOpen(0, 0.5),
                  "Identifiability: alpha this close to 0 or 1 is flagged at_bound.")
          .Number("weak_uncertainty", &O::weak_uncertainty, Range::Above(0),
                  "Identifiability: a standard deviation of alpha above this fraction of the "
                  "range flags the parameter weak: its morph moves the vertices less than the "
                  "calibration error.");
  return schema;
}

void FitOptions::Check() const {
  Schema().CheckValues(*this);
  CheckRegionWeights(region_weights);
  CheckOption(!estimate_scale || estimate_pose, "fit.estimate_scale",
              "needs fit.estimate_pose: true");
}

FitOptions FitOptions::FromConfig(const Config& config) { return ReadOptions<FitOptions>(config); }

}  // namespace headfit
