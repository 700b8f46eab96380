#include "fitting/box_qp.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

namespace headfit {
namespace {

constexpr double kKktTolerance = 1e-7;

struct Qp {
  Eigen::MatrixXd h;
  Eigen::VectorXd g, lo, hi;
};

Qp RandomQp(int n, int nb, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Qp qp;
  Eigen::MatrixXd a(n + 5, n);
  for (int i = 0; i < a.rows(); ++i) {
    for (int j = 0; j < n; ++j) a(i, j) = normal(rng);
  }
  qp.h = a.transpose() * a;
  qp.g.resize(n);
  for (int j = 0; j < n; ++j) qp.g[j] = 5.0 * normal(rng);
  qp.lo.resize(nb);
  qp.hi.resize(nb);
  for (int j = 0; j < nb; ++j) {
    const double x = uni(rng) < 0.2 ? 0.0 : (uni(rng) < 0.2 ? 1.0 : uni(rng));
    qp.lo[j] = -x;  // alpha in [0, 1] around the current value x
    qp.hi[j] = 1.0 - x;
  }
  return qp;
}

// KKT for the box: gradient zero on free variables, pointing outward at bounds.
double KktViolation(const Qp& qp, const Eigen::VectorXd& z) {
  const Eigen::VectorXd grad = qp.h * z + qp.g;
  double worst = 0.0;
  for (int k = 0; k < z.size(); ++k) {
    double v = std::abs(grad[k]);
    if (k < qp.lo.size()) {
      worst = std::max(worst, std::max(qp.lo[k] - z[k], z[k] - qp.hi[k]));
      if (z[k] <= qp.lo[k] + 1e-12) v = std::max(0.0, -grad[k]);
      if (z[k] >= qp.hi[k] - 1e-12) v = std::max(0.0, grad[k]);
    }
    worst = std::max(worst, v);
  }
  return worst;
}

TEST(BoxQpTest, ActiveSetSatisfiesKkt) {
  for (uint32_t seed = 1; seed <= 20; ++seed) {
    const Qp qp = RandomQp(15, 12, seed);
    const BoxQpResult r = SolveBoxQpActiveSet(qp.h, qp.g, qp.lo, qp.hi);
    EXPECT_LT(KktViolation(qp, r.z), kKktTolerance) << "seed " << seed;
  }
}

TEST(BoxQpTest, CeresAgreesWithActiveSet) {
  for (uint32_t seed = 1; seed <= 10; ++seed) {
    const Qp qp = RandomQp(15, 12, seed);
    const BoxQpResult a = SolveBoxQpActiveSet(qp.h, qp.g, qp.lo, qp.hi);
    const BoxQpResult c = SolveBoxQpCeres(qp.h, qp.g, qp.lo, qp.hi);
    EXPECT_LT((a.z - c.z).cwiseAbs().maxCoeff(), 1e-6) << "seed " << seed;
  }
}

TEST(BoxQpTest, UnconstrainedOptimumIsNewtonPoint) {
  Qp qp = RandomQp(6, 6, 3);
  qp.lo.setConstant(-1e9);
  qp.hi.setConstant(1e9);
  const BoxQpResult r = SolveBoxQpActiveSet(qp.h, qp.g, qp.lo, qp.hi);
  const Eigen::VectorXd newton = qp.h.ldlt().solve(-qp.g);
  EXPECT_LT((r.z - newton).cwiseAbs().maxCoeff(), 1e-9);
}

}  // namespace
}  // namespace headfit
