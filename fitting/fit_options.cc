#include "fitting/fit_options.h"

#include <cmath>

#include "core/error.h"
#include "fitting/region_weights.h"

namespace headfit {

void FitOptions::Check() const {
  CheckOption(solver == "ceres" || solver == "irls" || solver == "gd", "fit.solver",
              "must be \"ceres\", \"irls\" or \"gd\", got \"" + solver + "\"");
  CheckOption(phi == "count" || phi == "none" || phi == "jacobian", "fit.phi",
              "must be \"count\", \"none\" or \"jacobian\", got \"" + phi + "\"");
  CheckOption(phi_threshold >= 0.0 && phi_threshold < 1.0, "fit.phi_threshold",
              "must be in [0, 1)");
  CheckRegionWeights(region_weights);
  CheckOption(region_radius >= 0.0 && region_radius < 1.0, "fit.region_radius",
              "must be in [0, 1)");
  CheckOption(region_falloff >= 0.0 && region_falloff < 1.0, "fit.region_falloff",
              "must be in [0, 1)");
  CheckOption(tangential_weight >= 0.0 && tangential_weight <= 1.0, "fit.tangential_weight",
              "must be in [0, 1]");
  CheckOption(tangential_radius > 0.0 && tangential_radius < 1.0, "fit.tangential_radius",
              "must be in (0, 1)");
  CheckOption(std::isfinite(landmark_share) && landmark_share >= 0.0 && landmark_share <= 1e6,
              "fit.landmark_share", "must be a number in [0, 1e6]");
  CheckOption(std::isfinite(landmark_reprojection_px) && landmark_reprojection_px > 0.0,
              "fit.landmark_reprojection_px", "must be > 0");
  CheckOption(!estimate_scale || estimate_pose, "fit.estimate_scale",
              "needs fit.estimate_pose: true");
  CheckOption(max_iterations >= 1, "fit.max_iterations", "must be >= 1");
  CheckOption(function_tolerance >= 0.0, "fit.function_tolerance", "must be >= 0");
  CheckOption(parameter_tolerance >= 0.0, "fit.parameter_tolerance", "must be >= 0");
  CheckOption(irls_delta > 0.0 && irls_delta < 1.0, "fit.irls_delta", "must be in (0, 1)");
  CheckOption(gd_max_iterations >= 1, "fit.gd_max_iterations", "must be >= 1");
  CheckOption(gd_function_tolerance >= 0.0, "fit.gd_function_tolerance", "must be >= 0");
  CheckOption(blackbox_probe_step > 0.0 && blackbox_probe_step <= 0.5, "fit.blackbox_probe_step",
              "must be in (0, 0.5]");
  CheckOption(blackbox_inner_iterations >= 1, "fit.blackbox_inner_iterations", "must be >= 1");
  CheckOption(blackbox_max_evaluations >= 2, "fit.blackbox_max_evaluations", "must be >= 2");
  CheckOption(duplicate_cosine > 0.0 && duplicate_cosine <= 1.0, "fit.duplicate_cosine",
              "must be in (0, 1]");
  CheckOption(weak_uncertainty > 0.0, "fit.weak_uncertainty", "must be > 0");
  CheckOption(bound_tolerance >= 0.0 && bound_tolerance < 0.5, "fit.bound_tolerance",
              "must be in [0, 0.5)");
}

FitOptions FitOptions::FromConfig(const Config& config) {
  FitOptions o;
  o.solver = config.GetString("fit.solver");
  o.phi = config.GetString("fit.phi");
  o.phi_threshold = config.GetDouble("fit.phi_threshold");
  o.use_importance = config.GetBool("fit.use_importance");
  // A section of region name -> weight; configs/default.yaml declares every
  // known region (weight 1), so the config layer already rejects unknown
  // names and non-numbers; Check() repeats that for options built in code.
  const nlohmann::json regions =
      config.Section("fit").value("region_weights", nlohmann::json::object());
  if (!regions.is_null() && !regions.is_object()) {
    throw InputError("option 'fit.region_weights' must be a section (region: weight)");
  }
  for (auto it = regions.begin(); regions.is_object() && it != regions.end(); ++it) {
    if (!it.value().is_number()) {
      throw InputError("option 'fit.region_weights." + it.key() + "' must be a number");
    }
    o.region_weights[it.key()] = it.value().get<double>();
  }
  o.region_radius = config.GetDouble("fit.region_radius");
  o.region_falloff = config.GetDouble("fit.region_falloff");
  o.tangential_weight = config.GetDouble("fit.tangential_weight");
  o.tangential_radius = config.GetDouble("fit.tangential_radius");
  o.landmark_share = config.GetDouble("fit.landmark_share");
  o.landmark_reprojection_px = config.GetDouble("fit.landmark_reprojection_px");
  o.estimate_pose = config.GetBool("fit.estimate_pose");
  o.estimate_scale = config.GetBool("fit.estimate_scale");
  o.max_iterations = config.GetInt("fit.max_iterations");
  o.function_tolerance = config.GetDouble("fit.function_tolerance");
  o.parameter_tolerance = config.GetDouble("fit.parameter_tolerance");
  o.irls_delta = config.GetDouble("fit.irls_delta");
  o.gd_max_iterations = config.GetInt("fit.gd_max_iterations");
  o.gd_function_tolerance = config.GetDouble("fit.gd_function_tolerance");
  o.blackbox_probe_step = config.GetDouble("fit.blackbox_probe_step");
  o.blackbox_inner_iterations = config.GetInt("fit.blackbox_inner_iterations");
  o.blackbox_max_evaluations = config.GetInt("fit.blackbox_max_evaluations");
  o.duplicate_cosine = config.GetDouble("fit.duplicate_cosine");
  o.bound_tolerance = config.GetDouble("fit.bound_tolerance");
  o.weak_uncertainty = config.GetDouble("fit.weak_uncertainty");
  o.Check();
  return o;
}

}  // namespace headfit
