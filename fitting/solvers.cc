#include "fitting/solvers.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "core/error.h"
#include "core/log.h"
#include "fitting/box_qp.h"

namespace headfit {
namespace {

int PoseDims(const FitProblem& p) { return p.estimate_pose ? (p.estimate_scale ? 7 : 6) : 0; }

Eigen::VectorXd FreeValues(const Eigen::VectorXd& alpha, const std::vector<int>& free) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(free.size()));
  for (size_t k = 0; k < free.size(); ++k) x[k] = alpha[free[k]];
  return x;
}

Eigen::VectorXd WithFree(Eigen::VectorXd alpha, const std::vector<int>& free,
                         const Eigen::VectorXd& x) {
  for (size_t k = 0; k < free.size(); ++k) alpha[free[k]] = std::clamp(x[k], 0.0, 1.0);
  return alpha;
}

// The pose increment of z (after the free alpha entries) as a similarity
// acting on the current target C': rotation and scale about `centroid`.
FitPose PoseIncrement(const Eigen::VectorXd& z, int num_free, int pose_dims, double tau,
                      const Eigen::Vector3d& centroid) {
  FitPose d;
  if (pose_dims == 0) return d;
  const Eigen::Vector3d w = tau * z.segment<3>(num_free);
  const Eigen::Vector3d dt = tau * z.segment<3>(num_free + 3);
  const double ds = pose_dims == 7 ? tau * z[num_free + 6] : 0.0;
  const double angle = w.norm();
  if (angle > 0.0) d.rotation = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  d.scale = std::exp(ds);
  d.translation = centroid + dt - d.scale * d.rotation * centroid;
  return d;
}

// Largest change a pose increment makes, in length units (for the stopping test).
double PoseStepLength(const Eigen::VectorXd& z, int num_free, int pose_dims, double diagonal) {
  if (pose_dims == 0) return 0.0;
  double len = std::max(z.segment<3>(num_free).cwiseAbs().maxCoeff() * diagonal,
                        z.segment<3>(num_free + 3).cwiseAbs().maxCoeff());
  if (pose_dims == 7) len = std::max(len, std::abs(z[num_free + 6]) * diagonal);
  return len;
}

struct InnerSolve {
  Eigen::VectorXd z;
  bool ok = false;
};

// One IRLS step: reweight, linearise, solve the bounded inner problem.
// lo/hi bound the free alpha step. newton: the inner model takes the exact
// curvature of the norms (u_i (I - r^_i r^_i^T) instead of the majoriser's
// u_i I) at vertices whose residual is above delta.
InnerSolve IrlsStep(const NormalEquationBuilder& normal, const Vertices& vertices,
                    const Vertices& target_now, const Eigen::VectorXd& omega, double delta,
                    int pose_dims, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                    bool use_ceres, Eigen::Vector3d* centroid, bool newton = false) {
  const Vertices r = vertices - target_now;
  const Eigen::VectorXd norms = r.rowwise().norm();
  const Eigen::VectorXd u = omega.array() / norms.array().max(delta);
  Eigen::VectorXd radial;
  if (newton) {
    radial = (norms.array() > delta).select(u.array() / norms.array().square(), 0.0);
  }
  Vertices lever;
  if (pose_dims > 0) {
    const double total = u.sum();
    *centroid = (u.transpose() * target_now).transpose() / std::max(total, 1e-300);
    lever = target_now.rowwise() - centroid->transpose();
  }
  Eigen::MatrixXd h;
  Eigen::VectorXd g;
  normal.Build(r, u, lever, pose_dims, &h, &g, newton ? &radial : nullptr);
  InnerSolve out;
  const double max_diag = h.diagonal().maxCoeff();
  if (!(max_diag > 0.0)) return out;
  // A tiny Levenberg term keeps H positive definite when some parameter has
  // no support (it then simply does not move) without biasing the fixed point.
  h.diagonal().array() += 1e-12 * max_diag;
  const BoxQpResult qp =
      use_ceres ? SolveBoxQpCeres(h, g, lo, hi) : SolveBoxQpActiveSet(h, g, lo, hi);
  out.z = qp.z;
  out.ok = out.z.allFinite();
  return out;
}

}  // namespace

RowJacobian FreeColumns(const Eigen::SparseMatrix<double>& jacobian,
                        const std::vector<int>& free_params) {
  using Index = RowJacobian::StorageIndex;
  const Eigen::Index rows = jacobian.rows();
  const int kf = static_cast<int>(free_params.size());
  const bool increasing =
      std::is_sorted(free_params.begin(), free_params.end()) &&
      std::adjacent_find(free_params.begin(), free_params.end()) == free_params.end();
  // One named result (NRVO): Eigen 3.4's sparse matrices have no move
  // constructor, so every other return would copy it.
  RowJacobian out(rows, kf);
  if (!increasing) {
    // General selection (the fit's free list is always increasing).
    std::vector<Eigen::Triplet<double>> t;
    for (int k = 0; k < kf; ++k) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(jacobian, free_params[k]); it; ++it) {
        t.emplace_back(static_cast<int>(it.row()), k, it.value());
      }
    }
    out.setFromTriplets(t.begin(), t.end());
    return out;
  }
  // Column selection and transposition of the storage order in one counting
  // sort by row: visiting the columns in increasing order leaves every row's
  // entries sorted, as compressed row-major storage requires. (This runs after
  // every Jacobian evaluation; Eigen's generic conversion is several times
  // slower.)
  std::vector<Index> start(static_cast<size_t>(rows) + 1, 0);
  for (int p : free_params) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(jacobian, p); it; ++it) {
      ++start[static_cast<size_t>(it.row()) + 1];
    }
  }
  for (Eigen::Index r = 0; r < rows; ++r) start[r + 1] += start[r];
  out.resizeNonZeros(start[rows]);
  std::copy(start.begin(), start.end(), out.outerIndexPtr());
  Index* inner = out.innerIndexPtr();
  double* values = out.valuePtr();
  for (int k = 0; k < kf; ++k) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(jacobian, free_params[k]); it; ++it) {
      const Index at = start[it.row()]++;
      inner[at] = k;
      values[at] = it.value();
    }
  }
  return out;
}

bool SameSparse(const Eigen::SparseMatrix<double>& a, const Eigen::SparseMatrix<double>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols() || a.nonZeros() != b.nonZeros() ||
      !a.isCompressed() || !b.isCompressed()) {
    return false;
  }
  const Eigen::Index nnz = a.nonZeros();
  return std::equal(a.outerIndexPtr(), a.outerIndexPtr() + a.cols() + 1, b.outerIndexPtr()) &&
         std::equal(a.innerIndexPtr(), a.innerIndexPtr() + nnz, b.innerIndexPtr()) &&
         std::equal(a.valuePtr(), a.valuePtr() + nnz, b.valuePtr());
}

Eigen::MatrixXd ForwardDifferenceJacobian(const HeadModel& model, const Eigen::VectorXd& alpha,
                                          const Vertices& vertices,
                                          const std::vector<int>& free_params, double step) {
  const Eigen::VectorXd base = Flatten(vertices);
  Eigen::MatrixXd j(base.size(), static_cast<Eigen::Index>(free_params.size()));
  for (size_t k = 0; k < free_params.size(); ++k) {
    Eigen::VectorXd probe = alpha;
    const int p = free_params[k];
    const double h = alpha[p] + step <= 1.0 ? step : -step;
    probe[p] = alpha[p] + h;
    j.col(static_cast<Eigen::Index>(k)) = (Flatten(model.Evaluate(probe)) - base) / h;
  }
  return j;
}

namespace {

// One IRLS solve: the state its steps share (the iterate, the Jacobian and
// its normal-equation products, the kink and Newton bookkeeping), so that
// each step is a named method rather than a lambda inside one long loop.
class IrlsSolver {
 public:
  IrlsSolver(const FitProblem& problem, const FitOptions& options, bool use_ceres)
      : problem_(problem),
        options_(options),
        use_ceres_(use_ceres),
        model_(*problem.model),
        free_(problem.free_params),
        kf_(static_cast<int>(free_.size())),
        pd_(PoseDims(problem)),
        delta_(options.irls_delta * problem.diagonal),
        kink_tolerance_(1e-9 * problem.diagonal),
        side_lock_(Eigen::VectorXi::Zero(kf_)),
        looks_linear_(problem.jacobian_constant) {}

  SolverResult Solve() {
    Start();
    for (int iter = 0; iter < options_.max_iterations; ++iter) {
      if (Iterate() == Next::kStop) break;
    }
    res_.normal = normal_;
    return std::move(res_);
  }

 private:
  enum class Next { kContinue, kStop };

  // A line-search candidate.
  struct Trial {
    Eigen::VectorXd alpha;
    FitPose pose;
    Vertices vertices, target;
    double loss = 0.0;
  };

  // Newton acceleration. IRLS converges linearly (each step gains a roughly
  // constant factor, ~0.15 on the benchmark heads: 11-14 iterations). Once a
  // step decreases F by less than kNewtonAfter (relative) the residuals are
  // near their optimum and the inner model switches to the exact curvature
  // of the norms, which converges quadratically there (5-7 iterations in
  // all). Not from the start: when the optimum has zero residuals (exact
  // data) F is positively homogeneous around it, its curvature vanishes
  // along the way there and Newton steps overshoot, while the majoriser's
  // step is exact (there a step decreases F by ~100%, so the switch never
  // happens). A Newton step that does not decrease F at full length is
  // discarded and IRLS takes over again (for good after kMaxNewtonFailures).
  // Both models have the same gradient, so the fixed point - the optimum -
  // is the same.
  static constexpr double kNewtonAfter = 0.6;
  static constexpr int kMaxNewtonFailures = 2;

  // The starting point, its Jacobian (given or evaluated) and loss.
  void Start() {
    res_.alpha = problem_.start_alpha;
    res_.pose = problem_.start_pose;
    res_.vertices =
        problem_.start_vertices.rows() > 0 ? problem_.start_vertices : model_.Evaluate(res_.alpha);
    if (problem_.start_jacobian.rows() > 0) {
      res_.jacobian = problem_.start_jacobian;
    } else {
      RowJacobian j = FreeColumns(model_.Jacobian(res_.alpha), free_);
      res_.jacobian.swap(j);  // Eigen 3.4 sparse matrices copy on "move"
      ++res_.jacobian_evaluations;
    }
    target_now_ = res_.pose.Apply(problem_.target);
    res_.loss = WeightedLoss(res_.vertices, target_now_, problem_.omega);
    res_.loss_history.push_back(res_.loss);
    res_.termination = "max_iterations";
    normal_ = std::make_shared<const NormalEquationBuilder>(res_.jacobian);
  }

  // One iteration: the inner step, the line search, and acceptance or one of
  // the reasons to stop (recorded in res_.termination).
  Next Iterate() {
    if (res_.loss == 0.0) {
      res_.termination = "zero_loss";
      return Next::kStop;
    }
    const Eigen::VectorXd x = FreeValues(res_.alpha, free_);
    Eigen::VectorXd lo = -x;
    Eigen::VectorXd hi = Eigen::VectorXd::Ones(kf_) - x;
    for (int k = 0; k < kf_; ++k) {
      if (side_lock_[k] > 0) lo[k] = 0.0;
      if (side_lock_[k] < 0) hi[k] = 0.0;
    }
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    const InnerSolve step = IrlsStep(*normal_, res_.vertices, target_now_, problem_.omega, delta_,
                                     pd_, lo, hi, use_ceres_, &centroid, newton_);
    if (!step.ok) {
      if (newton_) {
        DropNewton();
        return Next::kContinue;
      }
      res_.termination = "no_support";
      return Next::kStop;
    }
    const double alpha_step = kf_ > 0 ? step.z.head(kf_).cwiseAbs().maxCoeff() : 0.0;
    const double pose_step = PoseStepLength(step.z, kf_, pd_, problem_.diagonal);
    if (alpha_step <= options_.parameter_tolerance &&
        pose_step <= options_.parameter_tolerance * problem_.diagonal) {
      if (RetryBeforeStopping()) return Next::kContinue;
      res_.termination = "parameter_tolerance";
      return Next::kStop;
    }
    Trial trial;
    const bool accepted = LineSearch(step, x, centroid, &trial);
    if (!accepted && newton_) {
      DropNewton();
      return Next::kContinue;
    }
    ++res_.iterations;
    if (!accepted) {
      if (RetryBeforeStopping()) return Next::kContinue;
      res_.termination = "no_descent";
      return Next::kStop;
    }
    return Accept(x, std::move(trial));
  }

  // Backtracking on the true loss (the majoriser guarantees descent for
  // linear models at tau = 1; kinks and the linearised rotation may not).
  // A Newton step gets the full length only (see kNewtonAfter). True when a
  // length decreased the loss; `trial` holds the last length tried.
  bool LineSearch(const InnerSolve& step, const Eigen::VectorXd& x, const Eigen::Vector3d& centroid,
                  Trial* trial) const {
    double tau = 1.0;
    const int max_trials = newton_ ? 1 : 12;
    for (int ls = 0; ls < max_trials; ++ls, tau *= 0.5) {
      trial->alpha = WithFree(res_.alpha, free_, x + tau * step.z.head(kf_));
      trial->pose = PoseIncrement(step.z, kf_, pd_, tau, centroid).After(res_.pose);
      trial->vertices = model_.Evaluate(trial->alpha);
      trial->target = pd_ > 0 ? trial->pose.Apply(problem_.target) : target_now_;
      trial->loss = WeightedLoss(trial->vertices, trial->target, problem_.omega);
      if (trial->loss <= res_.loss) return true;
    }
    return false;
  }

  // Moves to the accepted trial; re-linearises when the step crossed a kink
  // (its result missed the linear prediction), switches to Newton steps
  // once progress slows, and stops at the function tolerance.
  Next Accept(const Eigen::VectorXd& x, Trial trial) {
    const Eigen::VectorXd dx = FreeValues(trial.alpha, free_) - x;
    const Eigen::VectorXd predicted = Flatten(res_.vertices) + res_.jacobian * dx;
    const double mismatch = (Flatten(trial.vertices) - predicted).cwiseAbs().maxCoeff();
    const double rel = (res_.loss - trial.loss) / res_.loss;
    res_.alpha = trial.alpha;
    res_.pose = trial.pose;
    res_.vertices = std::move(trial.vertices);
    target_now_ = std::move(trial.target);
    res_.loss = trial.loss;
    res_.loss_history.push_back(res_.loss);
    tried_pieces_ = false;
    side_lock_.setZero();
    jacobian_current_ = mismatch <= kink_tolerance_;
    if (!jacobian_current_) RefreshJacobian();
    if (!newton_ && rel < kNewtonAfter && newton_failures_ < kMaxNewtonFailures) newton_ = true;
    if (rel < options_.function_tolerance &&
        dx.cwiseAbs().maxCoeff() < std::sqrt(options_.parameter_tolerance)) {
      if (TryOtherPieces()) return Next::kContinue;
      res_.termination = "function_tolerance";
      return Next::kStop;
    }
    return Next::kContinue;
  }

  void DropNewton() {
    newton_ = false;
    ++newton_failures_;
  }

  // Before giving up on a step: a stale Jacobian is re-evaluated first, then
  // the pieces on both sides of a kink are tried. False: really stop.
  bool RetryBeforeStopping() {
    if (!jacobian_current_) {
      RefreshJacobian();
      return true;
    }
    return TryOtherPieces();
  }

  void RefreshJacobian() {
    looks_linear_ = false;  // only a step that missed its prediction gets here
    RowJacobian j = FreeColumns(model_.Jacobian(res_.alpha), free_);
    res_.jacobian.swap(j);
    normal_ = std::make_shared<const NormalEquationBuilder>(res_.jacobian);
    ++res_.jacobian_evaluations;
    jacobian_current_ = true;
  }

  // At a kink the model reports the right-hand piece. When no step helps on
  // it, the pieces on both sides (Jacobians just below / above) are compared:
  // each kinked parameter takes the side whose one-sided slope of F
  // descends, and the next step may move it only into that side, where its
  // linearisation is exact. True when it changed the Jacobian.
  bool TryOtherPieces() {
    if (tried_pieces_ || looks_linear_) return false;
    tried_pieces_ = true;
    // Probe a little to either side: alpha may sit a rounding error away
    // from the kink on either side.
    Eigen::VectorXd below = res_.alpha, above = res_.alpha;
    for (int k : free_) {
      below[k] = std::max(0.0, below[k] - 1e-6);
      above[k] = std::min(1.0, above[k] + 1e-6);
    }
    const Eigen::SparseMatrix<double> j_above = model_.Jacobian(above);
    const Eigen::SparseMatrix<double> j_below = model_.Jacobian(below);
    res_.jacobian_evaluations += 2;
    // The same piece on both sides (linear models; kinked ones away from
    // their kinks): nothing to compare.
    if (SameSparse(j_above, j_below)) return false;
    const RowJacobian right = FreeColumns(j_above, free_);
    const RowJacobian left = FreeColumns(j_below, free_);
    const Eigen::SparseMatrix<double> diff = Eigen::SparseMatrix<double>(left - right);
    std::vector<bool> kinked(static_cast<size_t>(kf_), false);
    bool any = false;
    const double scale = 1e-12 * (1.0 + right.coeffs().cwiseAbs().maxCoeff());
    for (int k = 0; k < diff.outerSize(); ++k) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(diff, k); it; ++it) {
        if (std::abs(it.value()) > scale) kinked[k] = any = true;
      }
    }
    if (!any) return false;
    const Eigen::VectorXd g_right = LossGradient(res_.vertices, target_now_, problem_.omega, right);
    const Eigen::VectorXd g_left = LossGradient(res_.vertices, target_now_, problem_.omega, left);
    std::vector<bool> use_left(static_cast<size_t>(kf_), false);
    side_lock_.setZero();
    for (int k = 0; k < kf_; ++k) {
      if (!kinked[k]) continue;
      // Slope of F when increasing (right piece) / decreasing (left piece).
      const double up = g_right[k], down = -g_left[k];
      use_left[k] = down < 0.0 && down < up;
      side_lock_[k] = use_left[k] ? -1 : +1;
    }
    std::vector<Eigen::Triplet<double>> t;
    const Eigen::SparseMatrix<double> rc = right, lc = left;
    for (int k = 0; k < kf_; ++k) {
      const auto& src = use_left[k] ? lc : rc;
      for (Eigen::SparseMatrix<double>::InnerIterator it(src, k); it; ++it) {
        t.emplace_back(it.row(), k, it.value());
      }
    }
    RowJacobian mixed(right.rows(), kf_);
    mixed.setFromTriplets(t.begin(), t.end());
    res_.jacobian.swap(mixed);
    normal_ = std::make_shared<const NormalEquationBuilder>(res_.jacobian);
    jacobian_current_ = true;
    return true;
  }

  const FitProblem& problem_;
  const FitOptions& options_;
  const bool use_ceres_;
  const HeadModel& model_;
  const std::vector<int>& free_;
  const int kf_;
  const int pd_;
  const double delta_;
  // A step whose result differs from the linear prediction by more than this
  // crossed a kink: re-evaluate the Jacobian there.
  const double kink_tolerance_;

  SolverResult res_;
  Vertices target_now_;
  bool jacobian_current_ = true;  // evaluated at res_.alpha
  // Per-vertex products of res_.jacobian, rebuilt whenever it changes (and
  // handed on with the result for the identifiability analysis).
  std::shared_ptr<const NormalEquationBuilder> normal_;
  bool tried_pieces_ = false;
  Eigen::VectorXi side_lock_;  // +1 up only, -1 down only
  // No kinks seen (see FitProblem::jacobian_constant): nothing to compare.
  bool looks_linear_;
  bool newton_ = false;
  int newton_failures_ = 0;
};

}  // namespace

SolverResult SolveIrls(const FitProblem& problem, const FitOptions& options, bool use_ceres) {
  return IrlsSolver(problem, options, use_ceres).Solve();
}

SolverResult SolveBlackBox(const FitProblem& problem, const FitOptions& options, bool use_ceres) {
  const HeadModel& model = *problem.model;
  const std::vector<int>& free = problem.free_params;
  const int kf = static_cast<int>(free.size());
  const int pd = PoseDims(problem);
  const double delta = options.irls_delta * problem.diagonal;
  const int64_t calls_at_start = model.EvaluationCount();
  auto calls = [&]() { return model.EvaluationCount() - calls_at_start; };

  SolverResult res;
  res.alpha = problem.start_alpha;
  res.pose = problem.start_pose;
  res.vertices =
      problem.start_vertices.rows() > 0 ? problem.start_vertices : model.Evaluate(res.alpha);
  Eigen::MatrixXd jd = problem.start_dense_jacobian;
  if (jd.rows() == 0) {
    jd = ForwardDifferenceJacobian(model, res.alpha, res.vertices, free,
                                   options.blackbox_probe_step);
    ++res.jacobian_evaluations;
  }
  Vertices target_now = res.pose.Apply(problem.target);
  res.loss = WeightedLoss(res.vertices, target_now, problem.omega);
  res.loss_history.push_back(res.loss);
  res.termination = "max_evaluations";
  double radius = 1.0;  // trust box half-width in alpha
  // A full linearisation was made at res.alpha (jd may have had secant
  // updates from rejected steps since). Probing the same point again gives
  // the same Jacobian and the same rejected step: a generator whose output
  // does not change below some step (a quantised black box) then looped
  // between the two until blackbox_max_evaluations (5000 calls).
  bool linearised_here =
      problem.start_dense_jacobian.rows() == 0 || problem.start_dense_jacobian_probed;
  int no_gain = 0;
  while (calls() < options.blackbox_max_evaluations) {
    if (res.loss == 0.0) {
      res.termination = "zero_loss";
      break;
    }
    ++res.iterations;
    const NormalEquationBuilder normal(RowJacobian(jd.sparseView(1.0, 0.0)));
    const Eigen::VectorXd x = FreeValues(res.alpha, free);
    const Eigen::VectorXd base = Flatten(res.vertices);
    auto surrogate = [&](const Eigen::VectorXd& xs) { return Unflatten(base + jd * (xs - x)); };
    // Fit on the linearisation (no model calls).
    Eigen::VectorXd xs = x;
    FitPose pose_s = res.pose;
    Vertices ts = res.vertices;
    Vertices target_s = target_now;
    double fs = res.loss;
    for (int inner = 0; inner < options.blackbox_inner_iterations; ++inner) {
      Eigen::VectorXd lo(kf), hi(kf);
      for (int k = 0; k < kf; ++k) {
        lo[k] = std::min(0.0, std::max(0.0, x[k] - radius) - xs[k]);
        hi[k] = std::max(0.0, std::min(1.0, x[k] + radius) - xs[k]);
      }
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
      const InnerSolve step =
          IrlsStep(normal, ts, target_s, problem.omega, delta, pd, lo, hi, use_ceres, &centroid);
      if (!step.ok) break;
      const double alpha_step = kf > 0 ? step.z.head(kf).cwiseAbs().maxCoeff() : 0.0;
      const double pose_step = PoseStepLength(step.z, kf, pd, problem.diagonal);
      if (alpha_step <= options.parameter_tolerance &&
          pose_step <= options.parameter_tolerance * problem.diagonal) {
        break;
      }
      bool improved = false;
      double tau = 1.0;
      for (int ls = 0; ls < 12; ++ls, tau *= 0.5) {
        Eigen::VectorXd xn = xs + tau * step.z.head(kf);
        for (int k = 0; k < kf; ++k) {
          xn[k] = std::clamp(xn[k], std::max(0.0, x[k] - radius), std::min(1.0, x[k] + radius));
        }
        const FitPose pn = PoseIncrement(step.z, kf, pd, tau, centroid).After(pose_s);
        const Vertices tn = surrogate(xn);
        const Vertices cn = pd > 0 ? pn.Apply(problem.target) : target_s;
        const double fn = WeightedLoss(tn, cn, problem.omega);
        if (fn <= fs) {
          improved = fn < fs;
          xs = xn;
          pose_s = pn;
          ts = tn;
          target_s = cn;
          fs = fn;
          break;
        }
      }
      if (!improved) break;
    }
    const Eigen::VectorXd dx = xs - x;
    const double pose_change =
        (pose_s.Apply(problem.target) - target_now).rowwise().norm().maxCoeff();
    if ((kf == 0 || dx.cwiseAbs().maxCoeff() <= options.parameter_tolerance) &&
        pose_change <= options.parameter_tolerance * problem.diagonal) {
      if (!linearised_here && calls() + kf <= options.blackbox_max_evaluations) {
        jd = ForwardDifferenceJacobian(model, res.alpha, res.vertices, free,
                                       options.blackbox_probe_step);
        ++res.jacobian_evaluations;
        linearised_here = true;
        continue;
      }
      res.termination = "converged_on_linearisation";
      break;
    }
    // One real call at the proposal.
    const Eigen::VectorXd alpha_new = WithFree(res.alpha, free, xs);
    Vertices vertices_new = model.Evaluate(alpha_new);
    const Vertices target_new = pose_s.Apply(problem.target);
    const double loss_new = WeightedLoss(vertices_new, target_new, problem.omega);
    const double dxdx = dx.squaredNorm();
    if (dxdx > 0.0) {
      // Broyden rank-1 secant update: the linearisation now reproduces the
      // observed change along dx exactly.
      const Eigen::VectorXd dt = Flatten(vertices_new) - base;
      jd += ((dt - jd * dx) / dxdx) * dx.transpose();
    }
    if (loss_new < res.loss) {
      const double rel = (res.loss - loss_new) / res.loss;
      res.alpha = alpha_new;
      res.pose = pose_s;
      res.vertices = std::move(vertices_new);
      target_now = target_new;
      res.loss = loss_new;
      res.loss_history.push_back(res.loss);
      linearised_here = false;
      radius = std::min(1.0, 2.0 * std::max(radius, dx.cwiseAbs().maxCoeff()));
      no_gain = rel < options.function_tolerance ? no_gain + 1 : 0;
      if (no_gain >= 2) {
        res.termination = "function_tolerance";
        break;
      }
    } else {
      radius = 0.25 * std::max(dx.cwiseAbs().maxCoeff(), options.parameter_tolerance);
      if (radius < 1e-3 && !linearised_here) {
        if (calls() + kf > options.blackbox_max_evaluations) break;
        jd = ForwardDifferenceJacobian(model, res.alpha, res.vertices, free,
                                       options.blackbox_probe_step);
        ++res.jacobian_evaluations;
        linearised_here = true;
        radius = 0.1;
      } else if (radius < options.parameter_tolerance) {
        res.termination = "no_descent";
        break;
      }
    }
  }
  res.jacobian = jd.sparseView(1.0, 0.0);
  return res;
}

SolverResult SolveGradientDescent(const FitProblem& problem, const FitOptions& options) {
  const HeadModel& model = *problem.model;
  const std::vector<int>& free = problem.free_params;
  const int kf = static_cast<int>(free.size());
  const double delta = options.irls_delta * problem.diagonal;
  const double kink_tolerance = 1e-9 * problem.diagonal;
  const bool analytic = model.HasJacobian();

  SolverResult res;
  res.alpha = problem.start_alpha;
  res.pose = problem.start_pose;
  res.vertices =
      problem.start_vertices.rows() > 0 ? problem.start_vertices : model.Evaluate(res.alpha);
  auto linearise = [&]() {
    ++res.jacobian_evaluations;
    if (analytic) return FreeColumns(model.Jacobian(res.alpha), free);
    const Eigen::MatrixXd jd = ForwardDifferenceJacobian(model, res.alpha, res.vertices, free,
                                                         options.blackbox_probe_step);
    return RowJacobian(jd.sparseView(1.0, 0.0));
  };
  if (problem.start_jacobian.rows() > 0) {
    res.jacobian = problem.start_jacobian;
  } else if (problem.start_dense_jacobian.rows() > 0) {
    res.jacobian = problem.start_dense_jacobian.sparseView(1.0, 0.0);
  } else {
    res.jacobian = linearise();
  }
  Vertices target_now = res.pose.Apply(problem.target);
  Eigen::VectorXd norms;
  res.loss = WeightedLoss(res.vertices, target_now, problem.omega, &norms);
  res.loss_history.push_back(res.loss);
  res.termination = "max_iterations";
  double t = 0.0;
  int small_steps = 0;
  for (int iter = 0; iter < options.gd_max_iterations; ++iter) {
    if (res.loss == 0.0) {
      res.termination = "zero_loss";
      break;
    }
    ++res.iterations;
    if (problem.estimate_pose) {
      const Eigen::VectorXd u = problem.omega.array() / norms.array().max(delta);
      const FitPose pose = WeightedUmeyama(problem.target, res.vertices, u, problem.estimate_scale);
      const Vertices target = pose.Apply(problem.target);
      Eigen::VectorXd n;
      const double loss = WeightedLoss(res.vertices, target, problem.omega, &n);
      if (loss < res.loss) {
        res.pose = pose;
        target_now = target;
        res.loss = loss;
        norms = n;
      }
    }
    const Eigen::VectorXd grad =
        LossGradient(res.vertices, target_now, problem.omega, res.jacobian);
    const double gmax = kf > 0 ? grad.cwiseAbs().maxCoeff() : 0.0;
    if (!(gmax > 0.0)) {
      res.termination = "zero_gradient";
      break;
    }
    t = t == 0.0 ? 0.1 / gmax : 2.0 * t;
    const Eigen::VectorXd x = FreeValues(res.alpha, free);
    bool accepted = false;
    bool vanished = false;
    Eigen::VectorXd alpha_new, x_new;
    Vertices vertices_new;
    double loss_new = 0.0;
    for (int ls = 0; ls < 60; ++ls, t *= 0.5) {
      x_new = (x - t * grad).cwiseMax(0.0).cwiseMin(1.0);
      const Eigen::VectorXd d = x_new - x;
      if (d.cwiseAbs().maxCoeff() < 1e-15) {
        vanished = true;
        break;
      }
      alpha_new = WithFree(res.alpha, free, x_new);
      vertices_new = model.Evaluate(alpha_new);
      loss_new = WeightedLoss(vertices_new, target_now, problem.omega);
      if (loss_new <= res.loss + 1e-4 * grad.dot(d)) {
        accepted = true;
        break;
      }
    }
    if (!accepted) {
      res.termination = vanished ? "step_vanished" : "line_search_failed";
      break;
    }
    const Eigen::VectorXd dx = x_new - x;
    const double rel = (res.loss - loss_new) / res.loss;
    bool relinearise = !analytic;
    if (analytic) {
      const Eigen::VectorXd predicted = Flatten(res.vertices) + res.jacobian * dx;
      relinearise = (Flatten(vertices_new) - predicted).cwiseAbs().maxCoeff() > kink_tolerance;
    }
    res.alpha = alpha_new;
    res.vertices = std::move(vertices_new);
    res.loss = WeightedLoss(res.vertices, target_now, problem.omega, &norms);
    res.loss_history.push_back(res.loss);
    if (relinearise) res.jacobian = linearise();
    // Tiny accepted steps happen at the loss's kinks (zero residuals); only
    // a run of them means the descent has stalled.
    small_steps = rel < options.gd_function_tolerance ? small_steps + 1 : 0;
    if (small_steps >= 20) {
      res.termination = "function_tolerance";
      break;
    }
  }
  return res;
}

}  // namespace headfit
