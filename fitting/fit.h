// The fit stage's core: alpha-hat = argmin over [0,1]^K of
// F(alpha) = sum_i nu_i phi_i |C_i - T_i(alpha)|, optionally with a
// similarity of C estimated jointly. See solvers.h for the methods and
// fitting/README.md for figures.
#ifndef HEADFIT_FITTING_FIT_H_
#define HEADFIT_FITTING_FIT_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "fitting/fit_options.h"
#include "fitting/identifiability.h"
#include "fitting/loss.h"
#include "fitting/weights.h"
#include "models/model.h"

namespace headfit {

struct FitResult {
  Eigen::VectorXd alpha;  // all K parameters in [0,1]
  FitPose pose;           // C' = pose(C); identity unless estimated
  bool pose_estimated = false;
  Vertices fitted;            // T(alpha)
  Vertices target;            // C' (C in the model frame)
  Eigen::VectorXd residuals;  // |C'_i - T_i(alpha)|
  VertexWeights weights;
  double loss = 0.0;  // F at alpha, in the tangential metric when that is on
  std::string solver;
  std::string termination;
  int iterations = 0;
  int64_t model_evaluations = 0;  // calls of Xi during the fit
  int jacobian_evaluations = 0;
  double time_ms = 0.0;  // solve time, setup and solver
  double identifiability_ms = 0.0;
  std::vector<double> loss_history;
  std::vector<ParamIdentifiability> identifiability;  // one per parameter
};

// Throws InputError when C does not match the model's vertex count or is not
// finite.
// `landmark_confidence` scales the landmark term per landmark (weights.h);
// nullptr trusts every landmark fully.
// `start_alpha` (all K parameters, clamped to [0,1]; the unfitted ones stay
// neutral) is where the solver starts instead of the neutral alpha: the
// refinement's rounds start from the last round's optimum. The weights (phi)
// and the tangential metric are built at the neutral alpha either way, so F
// is the same function whatever the start.
FitResult FitModel(const HeadModel& model, const Vertices& calibrated, const FitOptions& options,
                   const LandmarkConfidence* landmark_confidence = nullptr,
                   const Eigen::VectorXd* start_alpha = nullptr);

}  // namespace headfit

#endif  // HEADFIT_FITTING_FIT_H_
