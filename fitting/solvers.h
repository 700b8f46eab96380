// The solvers of the fit stage. All minimise the same loss
// F(alpha, pose) = sum_i omega_i |T_i(alpha) - (s R C_i + t)| over alpha in
// [0,1]^K (only the model's fitted parameters move; the others stay at their
// neutral value) and, when asked, the similarity (R, t, s).
//
// How the non-squared norm is handled (ceres and irls): iteratively
// reweighted least squares (IRLS). At the current point with residual norms
// n_i, the loss is majorised by the quadratic
//   sum_i omega_i (|r_i|^2 / (2 n_i) + n_i / 2) >= sum_i omega_i |r_i|,
// equal at the current point, so minimising its bounded linearisation
// (weights u_i = omega_i / max(n_i, delta)) and then line-searching on the
// TRUE loss never increases F. IRLS was chosen over an exact smooth
// reformulation (e.g. residuals sqrt(omega_i |r_i|), or Ceres' SoftLOne loss)
// because: sqrt(|r|) has an unbounded derivative at r = 0, which breaks
// Gauss-Newton exactly where exact recovery happens; smooth pseudo-Huber
// losses change the optimum by O(delta); and with IRLS each inner problem is a
// bounded linear least-squares problem whose normal equations are only
// (K + pose) x (K + pose), which is what makes 100k-vertex models fast. The
// fixed point of IRLS satisfies the KKT conditions of the true loss (for
// residuals above delta, which is 1e-9 of the head size by default).
//
// Newton acceleration: once an IRLS step decreases F by less than 60 %, the
// inner model takes the exact curvature of the norms instead of the
// majoriser's (quadratic instead of linear convergence near the optimum;
// same gradient, so the same fixed point); see SolveIrls and README.md.
//
// The inner bounded solve: `ceres` hands 1/2 |L^T z + L^{-1} g|^2 (H = L L^T,
// the same objective as the weighted linearised least-squares problem) to
// Ceres with parameter bounds; `irls` uses a dedicated primal active-set
// method on H directly. The Jacobian is the model's analytic one when it has
// one (re-evaluated after every step whose outcome differs from the linear
// prediction, i.e. when a piecewise-linear model such as LAD crossed a kink),
// and forward differences from K+1 probes otherwise (black box, see
// SolveBlackBox).
//
// `gd` is projected gradient descent on F, the baseline: step
// alpha' = clip(alpha - t grad F) with Armijo backtracking (accept when
// F(alpha') <= F(alpha) + 1e-4 grad^T (alpha' - alpha), else halve t; the
// next iteration starts from 2t), stopping when the relative decrease stays
// below gd_function_tolerance for 20 iterations, the step vanishes, or after
// gd_max_iterations. With pose estimation, each iteration first takes a
// weighted Umeyama step (weights omega_i / n_i, a majorisation step as well).
#ifndef HEADFIT_FITTING_SOLVERS_H_
#define HEADFIT_FITTING_SOLVERS_H_

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "fitting/fit_options.h"
#include "fitting/loss.h"
#include "fitting/normal_equations.h"
#include "fitting/weights.h"
#include "models/model.h"

namespace headfit {

struct FitProblem {
  const HeadModel* model = nullptr;
  Vertices target;               // C as given
  Eigen::VectorXd omega;         // per-vertex loss weight
  std::vector<int> free_params;  // indices of the fitted parameters
  Eigen::VectorXd start_alpha;   // all K parameters, in [0,1]
  FitPose start_pose;
  bool estimate_pose = false;
  bool estimate_scale = false;
  double diagonal = 1.0;  // bounding-box diagonal: length scale
  // T(start_alpha) and the Jacobian there (free columns), if already known.
  Vertices start_vertices;
  RowJacobian start_jacobian;
  // The model's Jacobian was the same at start_alpha and at the corners
  // alpha = 0 and alpha = 1 of the free box: the fit treats the model as
  // linear until a step's outcome differs from its linear prediction (then
  // it is re-linearised as for any kinked model). Saves the two one-sided
  // Jacobians at the end, which look for a kink under the optimum.
  bool jacobian_constant = false;
  // Black box: the forward-difference Jacobian at start_alpha (3V x K_free).
  Eigen::MatrixXd start_dense_jacobian;
  // False when start_dense_jacobian is another pass's secant-updated one
  // rather than probes at start_alpha: the solver may then probe there.
  bool start_dense_jacobian_probed = true;
};

struct SolverResult {
  Eigen::VectorXd alpha;  // all K
  FitPose pose;
  Vertices vertices;  // T(alpha)
  double loss = 0.0;
  int iterations = 0;
  int jacobian_evaluations = 0;
  std::string termination;
  std::vector<double> loss_history;
  RowJacobian jacobian;  // free columns, at alpha (for identifiability)
  // The normal-equation builder of `jacobian`, when the solver made one.
  std::shared_ptr<const NormalEquationBuilder> normal;
};

// ceres (use_ceres = true) or irls, for models with a Jacobian.
SolverResult SolveIrls(const FitProblem& problem, const FitOptions& options, bool use_ceres);

// Black box (no Jacobian): starts from the K+1-probe linearisation in
// problem.start_dense_jacobian, fits on the linearisation (IRLS, bounded
// inner solves, within a trust box), evaluates the real model once at the
// result, updates the linearisation with that secant (Broyden rank-1), and
// repeats. When steps stop decreasing the real loss the trust box shrinks;
// when it is tiny and the Jacobian has been secant-updated, the model is
// re-linearised from K probes at the current point; the loop ends when even a
// fresh linearisation gives no decrease, the relative decrease falls below
// function_tolerance, or blackbox_max_evaluations is reached.
SolverResult SolveBlackBox(const FitProblem& problem, const FitOptions& options, bool use_ceres);

// Projected gradient descent (any model; numeric gradient for black boxes).
SolverResult SolveGradientDescent(const FitProblem& problem, const FitOptions& options);

// The model's Jacobian restricted to the free columns, row-major.
RowJacobian FreeColumns(const Eigen::SparseMatrix<double>& jacobian,
                        const std::vector<int>& free_params);

// Exact equality of two compressed sparse matrices (cheap: linear models
// return the same matrix everywhere).
bool SameSparse(const Eigen::SparseMatrix<double>& a, const Eigen::SparseMatrix<double>& b);

// Forward differences at alpha (T(alpha) given): one model call per free
// parameter; the step flips sign at the upper bound.
Eigen::MatrixXd ForwardDifferenceJacobian(const HeadModel& model, const Eigen::VectorXd& alpha,
                                          const Vertices& vertices,
                                          const std::vector<int>& free_params, double step);

}  // namespace headfit

#endif  // HEADFIT_FITTING_SOLVERS_H_
