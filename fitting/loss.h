// The fit loss F(alpha) = sum_i omega_i |C'_i - T_i(alpha)| (the plain,
// non-squared Euclidean distance per vertex) and the similarity C' = s R C + t
// that brings the calibrated model C into the model frame when the pose is
// estimated.
#ifndef HEADFIT_FITTING_LOSS_H_
#define HEADFIT_FITTING_LOSS_H_

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/mesh.h"
#include "fitting/weights.h"

namespace headfit {

// x -> scale * rotation * x + translation.
struct FitPose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1.0;

  Vertices Apply(const Vertices& points) const;
  // this after `first`: x -> this(first(x)).
  FitPose After(const FitPose& first) const;
};

// The weighted least-squares similarity (Umeyama 1991) mapping `from` onto
// `to`: argmin sum_i w_i |s R from_i + t - to_i|^2. Without scale s = 1.
FitPose WeightedUmeyama(const Vertices& from, const Vertices& to, const Eigen::VectorXd& weights,
                        bool with_scale);

// F = sum_i omega_i |model_i - target_i|; per-vertex norms if requested.
double WeightedLoss(const Vertices& model_vertices, const Vertices& target,
                    const Eigen::VectorXd& omega, Eigen::VectorXd* norms = nullptr);

// dF/dalpha for the columns of `jacobian` (dT/dalpha). Vertices with a zero
// residual contribute the zero subgradient.
Eigen::VectorXd LossGradient(const Vertices& model_vertices, const Vertices& target,
                             const Eigen::VectorXd& omega, const RowJacobian& jacobian);

// Flattens #V x 3 to a 3V vector (row 3i+c = vertex i coordinate c), the
// Jacobian's row order, and back.
Eigen::VectorXd Flatten(const Vertices& vertices);
Vertices Unflatten(const Eigen::VectorXd& flat);

}  // namespace headfit

#endif  // HEADFIT_FITTING_LOSS_H_
