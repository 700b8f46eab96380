#include "fitting/box_qp.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <vector>

#include "core/error.h"

namespace headfit {
namespace {

enum class Status { kFree, kAtLower, kAtUpper };

// The residual L^T z + y of the Ceres form; its Jacobian is the constant L^T.
class CholeskyResidual : public ceres::CostFunction {
 public:
  CholeskyResidual(const Eigen::MatrixXd& lt, const Eigen::VectorXd& y, int num_bounded)
      : lt_(lt), y_(y), num_bounded_(num_bounded) {
    const int m = static_cast<int>(lt.cols());
    set_num_residuals(static_cast<int>(lt.rows()));
    mutable_parameter_block_sizes()->push_back(num_bounded);
    if (m > num_bounded) mutable_parameter_block_sizes()->push_back(m - num_bounded);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const int n = static_cast<int>(lt_.rows());
    const int nf = static_cast<int>(lt_.cols()) - num_bounded_;
    Eigen::Map<Eigen::VectorXd> r(residuals, n);
    r = y_ +
        lt_.leftCols(num_bounded_) * Eigen::Map<const Eigen::VectorXd>(parameters[0], num_bounded_);
    if (nf > 0) {
      r += lt_.rightCols(nf) * Eigen::Map<const Eigen::VectorXd>(parameters[1], nf);
    }
    if (jacobians != nullptr) {
      using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
      if (jacobians[0] != nullptr) {
        Eigen::Map<RowMat>(jacobians[0], n, num_bounded_) = lt_.leftCols(num_bounded_);
      }
      if (nf > 0 && jacobians[1] != nullptr) {
        Eigen::Map<RowMat>(jacobians[1], n, nf) = lt_.rightCols(nf);
      }
    }
    return true;
  }

 private:
  const Eigen::MatrixXd lt_;
  const Eigen::VectorXd y_;
  int num_bounded_;
};

}  // namespace

BoxQpResult SolveBoxQpActiveSet(const Eigen::MatrixXd& h, const Eigen::VectorXd& g,
                                const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  const int n = static_cast<int>(h.rows());
  const int nb = static_cast<int>(lo.size());
  BoxQpResult result;
  result.z = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd& z = result.z;
  std::vector<Status> status(static_cast<size_t>(n), Status::kFree);
  for (int k = 0; k < nb; ++k) {
    if (!(lo[k] <= 0.0 && 0.0 <= hi[k])) throw InputError("box QP: z = 0 is infeasible");
    if (lo[k] == 0.0 && g[k] > 0.0) status[k] = Status::kAtLower;
    if (hi[k] == 0.0 && g[k] < 0.0) status[k] = Status::kAtUpper;
  }
  const double eps = 1e-13 * (1.0 + g.cwiseAbs().maxCoeff());
  const int max_changes = 10 * n + 20;
  std::vector<int> free_idx;
  for (int it = 0; it < max_changes; ++it) {
    ++result.iterations;
    free_idx.clear();
    for (int k = 0; k < n; ++k) {
      if (status[k] == Status::kFree) free_idx.push_back(k);
    }
    const int nf = static_cast<int>(free_idx.size());
    if (nf > 0) {
      // Newton point of the free block with the active variables held.
      Eigen::MatrixXd hff(nf, nf);
      Eigen::VectorXd rhs(nf);
      Eigen::VectorXd hz_active = h * z;  // includes the free part; subtract it
      for (int a = 0; a < nf; ++a) {
        const int ka = free_idx[a];
        double fixed_part = hz_active[ka];
        for (int b = 0; b < nf; ++b) {
          hff(a, b) = h(ka, free_idx[b]);
          fixed_part -= h(ka, free_idx[b]) * z[free_idx[b]];
        }
        rhs[a] = -(g[ka] + fixed_part);
      }
      const Eigen::VectorXd target = hff.llt().solve(rhs);
      // Longest feasible step towards it.
      double t = 1.0;
      int blocking = -1;
      bool blocking_lower = false;
      for (int a = 0; a < nf; ++a) {
        const int k = free_idx[a];
        if (k >= nb) continue;
        const double d = target[a] - z[k];
        if (d < 0.0 && z[k] + t * d < lo[k]) {
          t = (lo[k] - z[k]) / d;
          blocking = k;
          blocking_lower = true;
        } else if (d > 0.0 && z[k] + t * d > hi[k]) {
          t = (hi[k] - z[k]) / d;
          blocking = k;
          blocking_lower = false;
        }
      }
      t = std::max(0.0, std::min(1.0, t));
      for (int a = 0; a < nf; ++a) {
        const int k = free_idx[a];
        z[k] += t * (target[a] - z[k]);
        if (k < nb) z[k] = std::min(hi[k], std::max(lo[k], z[k]));
      }
      if (blocking >= 0) {
        status[blocking] = blocking_lower ? Status::kAtLower : Status::kAtUpper;
        z[blocking] = status[blocking] == Status::kAtLower ? lo[blocking] : hi[blocking];
        continue;
      }
    }
    // KKT: release the active variable whose multiplier has the wrong sign.
    const Eigen::VectorXd grad = h * z + g;
    int release = -1;
    double worst = eps;
    for (int k = 0; k < nb; ++k) {
      if (status[k] == Status::kAtLower && -grad[k] > worst) {
        worst = -grad[k];
        release = k;
      } else if (status[k] == Status::kAtUpper && grad[k] > worst) {
        worst = grad[k];
        release = k;
      }
    }
    if (release < 0) return result;
    status[release] = Status::kFree;
  }
  return result;  // iteration cap: z is feasible and improved, if not optimal
}

BoxQpResult SolveBoxQpCeres(const Eigen::MatrixXd& h, const Eigen::VectorXd& g,
                            const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  const int n = static_cast<int>(h.rows());
  const int nb = static_cast<int>(lo.size());
  BoxQpResult result;
  result.z = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd& z = result.z;
  const Eigen::LLT<Eigen::MatrixXd> llt(h);
  const Eigen::MatrixXd lt = llt.matrixU();  // L^T
  const Eigen::VectorXd y = llt.matrixL().solve(g);
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  // The Jacobian L^T is already well scaled.
  options.jacobi_scaling = false;
  options.minimizer_progress_to_stdout = false;
  options.logging_type = ceres::SILENT;
  // With bounds, Ceres follows every trust-region step by a projected
  // Armijo line search. Its default cubic interpolation evaluates the
  // Jacobian (n x n here) at every trial point; quadratic interpolation needs
  // only the cost, which on this quadratic is as good.
  options.line_search_interpolation_type = ceres::QUADRATIC;
  // Ceres' gradient is J^T r = L (L^T z + L^{-1} g) = H z + g, the gradient
  // of the QP, and its projected max-norm is exactly the KKT violation tested
  // below: stop as soon as that test will pass, typically right after the
  // first (Newton) step, instead of iterating to round-off.
  const double kkt_tolerance = 1e-10 * (1.0 + g.cwiseAbs().maxCoeff());
  options.function_tolerance = 1e-15;
  options.gradient_tolerance = 0.1 * kkt_tolerance;
  options.parameter_tolerance = 1e-14;
  options.num_threads = 1;
  // The problem is an exact quadratic: start with a huge trust region so the
  // first Levenberg-Marquardt step is (almost) the Newton step.
  options.initial_trust_region_radius = 1e12;
  // Ceres projects its trust-region steps onto the bounds, which can stall
  // (the radius collapses) while variables press against their bounds. So
  // variables that sit on a bound with the gradient pointing outwards are
  // held there and Ceres re-solves the rest, until the KKT conditions hold.
  std::vector<bool> held(static_cast<size_t>(n), false);
  Eigen::VectorXd grad = g;
  for (int k = 0; k < nb; ++k) {
    held[k] = (lo[k] == 0.0 && g[k] > 0.0) || (hi[k] == 0.0 && g[k] < 0.0);
  }
  // Short rounds: a variable that a (projected) step put on its bound stalls
  // the following trust-region steps until it is held (measured on LAD: 8
  // iterations and ~140 line-search trials per stalled round, 2 of them
  // useful), so a round is one trust-region step - with the huge initial
  // radius, the projected Newton step - and then the held set is updated.
  // A round that changes nothing gets twice the budget (the trust region
  // then has room to shrink), so progress is guaranteed. The Cholesky factor
  // L is computed once per inner problem and shared by all rounds.
  int budget = 1;
  for (int round = 0; round < 4 * n + 4; ++round) {
    options.max_num_iterations = budget;
    std::vector<int> free_bounded, free_unbounded;
    for (int k = 0; k < n; ++k) {
      if (held[k]) continue;
      (k < nb ? free_bounded : free_unbounded).push_back(k);
    }
    std::vector<int> order = free_bounded;
    order.insert(order.end(), free_unbounded.begin(), free_unbounded.end());
    const int nf = static_cast<int>(order.size());
    const int nfb = static_cast<int>(free_bounded.size());
    if (nf > 0) {
      Eigen::MatrixXd lt_free(n, nf);
      Eigen::VectorXd y_eff = y;
      for (int k = 0; k < n; ++k) {
        if (held[k]) y_eff += lt.col(k) * z[k];
      }
      Eigen::VectorXd zf(nf);
      for (int a = 0; a < nf; ++a) {
        lt_free.col(a) = lt.col(order[a]);
        zf[a] = z[order[a]];
      }
      // Blocks: bounded free variables, then unbounded ones (both optional).
      const int first = nfb > 0 ? nfb : nf;
      ceres::Problem::Options problem_options;
      ceres::Problem problem(problem_options);
      std::vector<double*> blocks{zf.data()};
      if (nfb > 0 && nf > nfb) blocks.push_back(zf.data() + nfb);
      problem.AddResidualBlock(new CholeskyResidual(lt_free, y_eff, first), nullptr, blocks);
      for (int a = 0; a < nfb; ++a) {
        problem.SetParameterLowerBound(zf.data(), a, lo[order[a]]);
        problem.SetParameterUpperBound(zf.data(), a, hi[order[a]]);
      }
      ceres::Solver::Summary summary;
      ceres::Solve(options, &problem, &summary);
      result.iterations += static_cast<int>(summary.iterations.size());
      for (int a = 0; a < nf; ++a) {
        z[order[a]] = a < nfb ? std::clamp(zf[a], lo[order[a]], hi[order[a]]) : zf[a];
      }
    }
    grad = h * z + g;
    // New held set: on a bound with an outward gradient (a valid multiplier).
    double violation = 0.0;
    bool changed = false;
    for (int k = 0; k < n; ++k) {
      bool hold = false;
      if (k < nb) {
        hold = (z[k] <= lo[k] && grad[k] > 0.0) || (z[k] >= hi[k] && grad[k] < 0.0);
      }
      if (!hold) violation = std::max(violation, std::abs(grad[k]));
      changed = changed || held[k] != hold;
      held[k] = hold;
    }
    budget = changed ? 1 : std::min(2 * budget, 64);
    // Otherwise another round: a new held set, or a restart of the trust
    // region from the current point.
    if (violation <= kkt_tolerance) break;
  }
  return result;
}

}  // namespace headfit
