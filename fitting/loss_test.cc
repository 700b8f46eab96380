#include "fitting/loss.h"

#include <gtest/gtest.h>

#include <random>

#include "fitting/solvers.h"
#include "fitting/test_models.h"
#include "fitting/weights.h"

namespace headfit {
namespace {

constexpr double kGradientTolerance = 1e-5;  // relative, central differences

TEST(LossTest, GradientMatchesFiniteDifferences) {
  testing::TestModelSpec spec;
  spec.kind = testing::TestModelSpec::Kind::kLinear;
  const auto model = testing::MakeTestModel(spec);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uni(0.2, 0.8);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd alpha(model->NumParams());
  for (int k = 0; k < alpha.size(); ++k) alpha[k] = uni(rng);
  Vertices target = model->Evaluate(model->NeutralAlpha());
  for (Eigen::Index i = 0; i < target.rows(); ++i) {
    for (int c = 0; c < 3; ++c) target(i, c) += normal(rng);
  }
  Eigen::VectorXd omega = Eigen::VectorXd::Ones(model->NumVertices());
  for (int i = 0; i < omega.size(); i += 3) omega[i] = 0.25;
  std::vector<int> free(static_cast<size_t>(model->NumParams()));
  for (int k = 0; k < model->NumParams(); ++k) free[k] = k;
  const RowJacobian j = FreeColumns(model->Jacobian(alpha), free);
  const Eigen::VectorXd grad = LossGradient(model->Evaluate(alpha), target, omega, j);
  const double h = 1e-6;
  for (int k = 0; k < alpha.size(); ++k) {
    Eigen::VectorXd ap = alpha, am = alpha;
    ap[k] += h;
    am[k] -= h;
    const double fd = (WeightedLoss(model->Evaluate(ap), target, omega) -
                       WeightedLoss(model->Evaluate(am), target, omega)) /
                      (2.0 * h);
    EXPECT_NEAR(grad[k], fd, kGradientTolerance * std::max(1.0, std::abs(fd))) << "param " << k;
  }
}

TEST(LossTest, LossIsNonSquaredWeightedNorm) {
  Vertices a = Vertices::Zero(2, 3), b = Vertices::Zero(2, 3);
  b(0, 0) = 3.0;
  b(0, 1) = 4.0;  // distance 5
  b(1, 2) = 2.0;  // distance 2
  Eigen::VectorXd omega(2);
  omega << 0.5, 2.0;
  Eigen::VectorXd norms;
  EXPECT_DOUBLE_EQ(WeightedLoss(a, b, omega, &norms), 0.5 * 5.0 + 2.0 * 2.0);
  EXPECT_DOUBLE_EQ(norms[0], 5.0);
}

TEST(LossTest, UmeyamaRecoversSimilarity) {
  std::mt19937 rng(2);
  std::normal_distribution<double> normal(0.0, 1.0);
  Vertices from(50, 3);
  for (Eigen::Index i = 0; i < from.rows(); ++i) {
    from.row(i) << normal(rng), normal(rng), normal(rng);
  }
  FitPose truth;
  truth.rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  truth.translation << 1.0, -2.0, 0.5;
  truth.scale = 1.3;
  const Vertices to = truth.Apply(from);
  const FitPose est = WeightedUmeyama(from, to, Eigen::VectorXd::Ones(50), true);
  EXPECT_LT((est.rotation - truth.rotation).norm(), 1e-10);
  EXPECT_LT((est.translation - truth.translation).norm(), 1e-10);
  EXPECT_NEAR(est.scale, 1.3, 1e-10);
  const FitPose composed = truth.After(truth);
  EXPECT_LT((composed.Apply(from) - truth.Apply(truth.Apply(from))).norm(), 1e-9);
}

TEST(WeightsTest, SeamCopiesShareWeightAndPhiCountsParams) {
  testing::TestModelSpec spec;
  spec.importance = false;
  const auto model = testing::MakeTestModel(spec);
  std::vector<int> free(static_cast<size_t>(model->NumParams()));
  for (int k = 0; k < model->NumParams(); ++k) free[k] = k;
  const RowJacobian j = FreeColumns(model->Jacobian(model->NeutralAlpha()), free);
  const auto movement = VertexMovement({&j}, model->NumVertices());
  FitOptions options;
  const VertexWeights w = ComputeVertexWeights(*model, movement, 300.0, options);
  const std::vector<int> weld = model->WeldMap();
  int seams = 0;
  for (int i = 0; i < model->NumVertices(); ++i) {
    if (weld[i] != i) {
      ++seams;
      EXPECT_DOUBLE_EQ(w.nu[i], 0.5);
      EXPECT_DOUBLE_EQ(w.nu[weld[i]], 0.5);
    }
    if (w.moving_params[i] == 0) {
      EXPECT_EQ(w.phi[i], 0.0);
    } else {
      EXPECT_DOUBLE_EQ(w.phi[i], 1.0 / w.moving_params[i]);
    }
    EXPECT_DOUBLE_EQ(w.omega[i], w.nu[i] * w.phi[i]);
  }
  EXPECT_GT(seams, 0);
  EXPECT_GT(w.moving_params.maxCoeff(), 1);  // overlapping targets exist
  options.phi = "none";
  EXPECT_EQ(ComputeVertexWeights(*model, movement, 300.0, options).phi.minCoeff(), 1.0);
}

}  // namespace
}  // namespace headfit
