// How well the data determine each parameter at the optimum.
//
// With A = [J | pose columns] (J = dT/dalpha at the optimum) and the loss
// weights Omega, G = A^T Omega A is the weighted Gauss-Newton matrix:
//  - sensitivity_k = sum_i omega_i |J_ik|: first-order change of the loss per
//    unit change of alpha_k when the fit is exact (the loss is a sum of
//    norms, so this, not a curvature, is its local slope);
//  - std_per_unit_noise_k: standard deviation of alpha_k for i.i.d. vertex
//    noise of 1 model unit per coordinate, from the weighted least-squares
//    sandwich G^+ (A^T Omega^2 A) G^+ (pose marginalised);
//  - uncertainty_k = that times the residual RMS of the supported vertices
//    (blind to what C gets wrong inside the model's span; the fit stage
//    folds in a figure measured by resampling, CombineUncertainty);
//  - flags: no_weighted_support (the targets touch only zero-weight
//    vertices), near_duplicate (|cosine| of weighted target columns above
//    fit.duplicate_cosine; `duplicates` names the partners), scale_ambiguous
//    / pose_ambiguous (a column nearly equal to the scale / a rigid motion
//    column when the pose is free), undetermined (in the null space of G),
//    weak (uncertainty above fit.weak_uncertainty: the data cannot place
//    it), at_bound (within fit.bound_tolerance of 0 or 1), not_fitted, and
//    with CombineUncertainty at_bound_untrusted.
#ifndef HEADFIT_FITTING_IDENTIFIABILITY_H_
#define HEADFIT_FITTING_IDENTIFIABILITY_H_

#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fitting/fit_options.h"
#include "fitting/normal_equations.h"
#include "fitting/weights.h"
#include "models/model.h"

namespace headfit {

struct ParamIdentifiability {
  double sensitivity = 0.0;
  double std_per_unit_noise = 0.0;  // < 0: undetermined (infinite)
  double uncertainty = 0.0;         // < 0: undetermined (infinite)
  // With CombineUncertainty: the residual-based figure and the resampled one
  // that `uncertainty` then combines (< 0: not computed).
  double uncertainty_noise = -1.0;
  double uncertainty_resampled = -1.0;
  // How much of a change of the parameter the method follows (resampled;
  // NaN: not measured).
  double response = std::numeric_limits<double>::quiet_NaN();
  double max_cosine = 0.0;          // against another parameter
  std::vector<std::string> flags;
  std::vector<std::string> duplicates;
  bool identifiable = true;

  bool HasFlag(const std::string& flag) const;
  nlohmann::json ToJson() const;
};

// One entry per model parameter. `jacobian` has the free columns;
// `residual` = T(alpha) - C'; `target` = C' (for the pose columns).
// `normal`: the solver's NormalEquationBuilder of `jacobian`, if it has one
// (saves rebuilding the per-vertex products).
std::vector<ParamIdentifiability> AnalyseIdentifiability(
    const HeadModel& model, const std::vector<int>& free_params, const Eigen::VectorXd& alpha,
    const RowJacobian& jacobian, const Eigen::VectorXd& omega, const Vertices& residual,
    const Vertices& target, bool estimate_pose, bool estimate_scale, const FitOptions& options,
    const NormalEquationBuilder* normal = nullptr);

// Folds a per-parameter uncertainty measured by resampling the whole method
// (all K parameters, 0 where none) into each fitted parameter's:
// uncertainty = sqrt(noise^2 + resampled^2) (the resampled faces keep the
// photos' one noise draw, so it is not in their spread), and the flags
// follow it: weak above fit.weak_uncertainty, at_bound_untrusted when a
// parameter sits at a bound with an uncertainty above half that (the bound,
// not the photos, holds it there).
// `response` (optional, all K) is recorded beside it.
void CombineUncertainty(const Eigen::VectorXd& resampled, const FitOptions& options,
                        std::vector<ParamIdentifiability>* identifiability,
                        const Eigen::VectorXd* response = nullptr);

}  // namespace headfit

#endif  // HEADFIT_FITTING_IDENTIFIABILITY_H_
