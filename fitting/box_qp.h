// Bounded quadratic programs min_z 1/2 z^T H z + g^T z subject to
// lo_k <= z_k <= hi_k for the first lo.size() variables (the rest are free):
// the inner problem of every IRLS iteration of the fit (H = A^T U A, K x K
// plus the pose variables). H must be symmetric positive definite.
#ifndef HEADFIT_FITTING_BOX_QP_H_
#define HEADFIT_FITTING_BOX_QP_H_

#include <Eigen/Core>

namespace headfit {

struct BoxQpResult {
  Eigen::VectorXd z;
  int iterations = 0;  // active-set changes / Ceres iterations
};

// Primal active-set method: exact on convergence (finite number of active-set
// changes); one Cholesky of the free block per change. z = 0 must be feasible.
BoxQpResult SolveBoxQpActiveSet(const Eigen::MatrixXd& h, const Eigen::VectorXd& g,
                                const Eigen::VectorXd& lo, const Eigen::VectorXd& hi);

// The same problem as a bounded Ceres least-squares problem
// 1/2 |L^T z + L^{-1} g|^2 (H = L L^T), solved with Ceres' trust-region
// minimiser, which projects its steps onto the bounds.
BoxQpResult SolveBoxQpCeres(const Eigen::MatrixXd& h, const Eigen::VectorXd& g,
                            const Eigen::VectorXd& lo, const Eigen::VectorXd& hi);

}  // namespace headfit

#endif  // HEADFIT_FITTING_BOX_QP_H_
