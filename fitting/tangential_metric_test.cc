#include "fitting/tangential_metric.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/config.h"
#include "core/testing.h"
#include "fitting/fit.h"

namespace headfit {
namespace {

std::unique_ptr<HeadModel> SampleModel() {
  return LoadModel(testing::SourceDir() / "sample_data/model");
}

Vertices Neutral(const HeadModel& model) { return model.Evaluate(model.NeutralAlpha()); }

Eigen::VectorXd RandomAlpha(const HeadModel& model, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.2, 0.8);
  Eigen::VectorXd a = model.NeutralAlpha();
  for (int k = 0; k < model.NumParams(); ++k) {
    if (model.Params()[k].fitted) a[k] = uni(rng);
  }
  return a;
}

double MeanAbsError(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).cwiseAbs().mean();
}

TEST(TangentialMetricTest, DefaultConfigTurnsTheMetricOn) {
  const FitOptions options =
      FitOptions::FromConfig(Config::Load(DefaultConfigPath(), std::nullopt, {}));
  EXPECT_GT(options.tangential_weight, 0.0);
  EXPECT_LT(options.tangential_weight, 1.0);
  EXPECT_GT(options.tangential_radius, 0.0);
}

TEST(TangentialMetricTest, WeightOneOrNoLandmarksGiveTheIdentity) {
  const auto model = SampleModel();
  EXPECT_TRUE(MakeTangentialMetric(*model, Neutral(*model), 1.0, 0.03).IsIdentity());
}

TEST(TangentialMetricTest, KeepsTheNormalAndShrinksTheTangentAwayFromLandmarks) {
  const auto model = SampleModel();
  const Vertices base = Neutral(*model);
  const double floor = 0.3;
  const TangentialMetric metric = MakeTangentialMetric(*model, base, floor, 0.03);
  ASSERT_EQ(metric.roots.size(), static_cast<size_t>(base.rows()));
  const std::vector<int> weld = model->WeldMap();
  // At every landmark vertex the metric is (nearly) Euclidean.
  for (const LandmarkBinding& b : model->Landmarks().bindings) {
    if (b.vertex < 0) continue;
    EXPECT_NEAR(metric.tangential_weight[b.vertex], 1.0, 1e-12) << "landmark " << b.ibug_index;
  }
  int far = 0;
  for (Eigen::Index i = 0; i < base.rows(); ++i) {
    const double w = metric.tangential_weight[i];
    ASSERT_GE(w, floor - 1e-12);
    ASSERT_LE(w, 1.0 + 1e-12);
    if (w <= floor + 1e-12) ++far;
    const Eigen::Matrix3d& p = metric.roots[i];
    EXPECT_TRUE(p.isApprox(p.transpose(), 1e-12));
    EXPECT_TRUE(p.isApprox(metric.roots[weld[i]], 1e-12)) << "seam copy " << i;
    // Its eigenvalues: 1 across the surface, sqrt(w) twice along it.
    EXPECT_NEAR(p.trace(), 1.0 + 2.0 * std::sqrt(w), 1e-9);
    EXPECT_NEAR(p.determinant(), w, 1e-9);
  }
  // Most of the head is far from every landmark (the back, the scalp).
  EXPECT_GT(far, base.rows() / 2);
}

TEST(TangentialMetricTest, MetricModelIsTheProjectedModelWithItsJacobian) {
  const auto model = SampleModel();
  const TangentialMetric metric = MakeTangentialMetric(*model, Neutral(*model), 0.3, 0.03);
  const MetricModel seen(*model, metric);
  const Eigen::VectorXd alpha = RandomAlpha(*model, 3);
  const Vertices t = model->Evaluate(alpha);
  const Vertices pt = seen.Evaluate(alpha);
  for (Eigen::Index i = 0; i < t.rows(); i += 97) {
    EXPECT_TRUE(pt.row(i).transpose().isApprox(metric.roots[i] * t.row(i).transpose(), 1e-12));
  }
  // The sample model is linear: a finite difference is exact up to rounding.
  const Eigen::SparseMatrix<double> j = seen.Jacobian(alpha);
  const int k = model->FindParam("nose-length");
  ASSERT_GE(k, 0);
  Eigen::VectorXd moved = alpha;
  moved[k] += 0.1;
  const Vertices diff = (seen.Evaluate(moved) - pt) / 0.1;
  const Eigen::VectorXd column = Eigen::VectorXd(j.col(k));
  double worst = 0.0;
  for (Eigen::Index i = 0; i < diff.rows(); ++i) {
    for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(diff(i, c) - column[3 * i + c]));
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(TangentialMetricTest, ExactDataIsStillRecoveredExactlyWithAPose) {
  const auto model = SampleModel();
  const Eigen::VectorXd truth = RandomAlpha(*model, 5);
  // C in another frame: the fit's pose brings it back.
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  const Vertices target = ((1.04 * (model->Evaluate(truth) * rotation.transpose())).rowwise() +
                           Eigen::RowVector3d(3.0, -2.0, 1.0));
  FitOptions options;
  options.estimate_pose = true;
  options.estimate_scale = true;
  options.tangential_weight = 0.3;
  const FitResult r = FitModel(*model, target, options);
  const Eigen::VectorXd free_error = (r.alpha - truth).cwiseAbs();
  EXPECT_LT(free_error.maxCoeff(), 1e-4);
  EXPECT_LT(r.loss, 1e-3);
}

// The purpose: C slid along its surface away from the landmarks (what the
// calibration cannot see) costs the tangential metric less parameter error.
TEST(TangentialMetricTest, TangentialSlidingOfCHurtsLessThanInTheEuclideanLoss) {
  const auto model = SampleModel();
  const Vertices base = Neutral(*model);
  const Vertices normals = VertexNormals(base, model->GetFaces());
  const TangentialMetric metric = MakeTangentialMetric(*model, base, 0.3, 0.03);
  double euclidean_error = 0.0, metric_error = 0.0;
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    const Eigen::VectorXd truth = RandomAlpha(*model, seed);
    Vertices slid = model->Evaluate(truth);
    // A smooth 1.5 mm sliding along the surface (the up direction projected
    // onto the tangent plane), fading out at the landmarks.
    const Eigen::Vector3d up = model->Frame().up.normalized();
    for (Eigen::Index i = 0; i < slid.rows(); ++i) {
      const Eigen::Vector3d n = normals.row(i).transpose().normalized();
      Eigen::Vector3d along = up - up.dot(n) * n;
      if (along.norm() < 1e-6) continue;
      const double fade = (1.0 - metric.tangential_weight[i]) / 0.7;
      const double wave = std::sin(0.05 * base(i, 0) + seed) * std::cos(0.04 * base(i, 2));
      slid.row(i) += (1.5 * fade * wave * along.normalized()).transpose();
    }
    FitOptions options;
    options.estimate_pose = true;
    options.estimate_scale = true;
    options.tangential_weight = 1.0;
    euclidean_error += MeanAbsError(FitModel(*model, slid, options).alpha, truth);
    options.tangential_weight = 0.3;
    metric_error += MeanAbsError(FitModel(*model, slid, options).alpha, truth);
  }
  std::cout << "param_mae over 3 slid heads: euclidean " << euclidean_error / 3 << ", metric "
            << metric_error / 3 << "\n";
  // Measured: 0.054 -> 0.046 (tangential_weight 0.3, radius 0.03).
  EXPECT_LT(metric_error, 0.9 * euclidean_error);
}

}  // namespace
}  // namespace headfit
