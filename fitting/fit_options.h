// Options of the fit stage (config section "fit"). See configs/default.yaml
// for the user-facing documentation of every key.
#ifndef HEADFIT_FITTING_FIT_OPTIONS_H_
#define HEADFIT_FITTING_FIT_OPTIONS_H_

#include <map>
#include <string>

#include "core/config.h"
#include "core/options.h"

namespace headfit {

struct FitOptions {
  // "ceres" (IRLS with bounded Ceres inner solves, the default), "irls"
  // (IRLS with a dedicated active-set inner solve) or "gd" (projected
  // gradient descent, the baseline of the original method).
  std::string solver = "ceres";
  // phi_i: "count" (1 / m_i), "none" (1 everywhere) or "jacobian"
  // (inverse Jacobian row norm, normalised to median 1).
  std::string phi = "count";
  // A parameter moves vertex i when its full-range displacement exceeds this
  // fraction of the base mesh's bounding-box diagonal.
  double phi_threshold = 1e-4;
  // nu_i from the model's importance data; false = uniform.
  bool use_importance = true;
  // Region weights (region name -> factor >= 0) multiplying nu; regions come
  // from the model's landmarks (see region_weights.h). Missing names and
  // weight 1 change nothing.
  std::map<std::string, double> region_weights;
  // Full region weight within this fraction of the head height of a region's
  // landmarks, then a smooth fade to 1 over region_falloff x head height.
  double region_radius = 0.06;
  double region_falloff = 0.04;
  // Residual metric (tangential_metric.h): the weight of a residual's
  // component along the surface far from the landmarks (1 = the plain
  // Euclidean loss; then no second pass), and the radius (fraction of the
  // head height) within which the landmarks make it trusted.
  double tangential_weight = 0.01;
  double tangential_radius = 0.03;
  // Weight of the model's landmark points, all together, as a multiple of
  // the total vertex weight sum_i omega_i (weights.h); 0 = no landmark term.
  double landmark_share = 30.0;
  // The pixel scale of a landmark's confidence exp(-(e / this)^2), e = its
  // multi-view reprojection error (reconstruct/landmarks3d.json).
  double landmark_reprojection_px = 1.0;
  // Estimate rotation and translation of C jointly with alpha.
  bool estimate_pose = true;
  // With estimate_pose: also estimate a uniform scale.
  bool estimate_scale = true;
  // Outer iterations (one linearisation + one bounded inner solve each).
  int max_iterations = 200;
  // Stop when the relative loss decrease of an iteration is below this.
  double function_tolerance = 1e-10;
  // ... and the largest parameter change is below this.
  double parameter_tolerance = 1e-9;
  // Floor of |r_i| in the IRLS weights, fraction of the bounding-box diagonal.
  double irls_delta = 1e-9;
  // gd: iteration limit, and the relative decrease below which 20
  // consecutive iterations stop it.
  int gd_max_iterations = 20000;
  double gd_function_tolerance = 1e-12;
  // Black box: forward-difference step (in alpha) of the K+1 probes.
  double blackbox_probe_step = 1e-3;
  // Black box: IRLS iterations on the linearisation per real model call.
  int blackbox_inner_iterations = 30;
  // Black box: maximum number of model evaluations.
  int blackbox_max_evaluations = 5000;
  // Identifiability: weighted target columns with |cosine| above this are
  // flagged near_duplicate (and scale_ambiguous against the scale direction).
  double duplicate_cosine = 0.99;
  // Identifiability: a parameter this close to 0 or 1 is flagged at_bound.
  double bound_tolerance = 1e-6;
  // Identifiability: a parameter whose estimated standard deviation (from
  // the fit's residual) exceeds this fraction of its range is flagged weak
  // and not identifiable: its morph moves the vertices less than the
  // calibration error (e.g. a 0.2 mm target against 1 mm of noise).
  double weak_uncertainty = 0.1;

  // Key, valid values and documentation of every option above.
  static const OptionSchema<FitOptions>& Schema();
  // Throws InputError("option 'fit.<key>': ...").
  void Check() const;
  static FitOptions FromConfig(const Config& config);
};

}  // namespace headfit

#endif  // HEADFIT_FITTING_FIT_OPTIONS_H_
