// Slow: the generated 100k-vertex, K = 200 model.
#include <gtest/gtest.h>

#include <random>

#include "fitting/fit.h"
#include "fitting/test_models.h"

namespace headfit {
namespace {

TEST(FitSlowTest, ExactRecoveryOnLargeLinearModel) {
  const auto model = testing::MakeLargeLinearModel();
  ASSERT_GE(model->NumVertices(), 100000);
  ASSERT_EQ(model->NumParams(), 200);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Eigen::VectorXd truth(model->NumParams());
  for (int k = 0; k < truth.size(); ++k) truth[k] = uni(rng);
  for (const std::string solver : {"ceres", "irls"}) {
    FitOptions options;
    options.solver = solver;
    const FitResult r = FitModel(*model, model->Evaluate(truth), options);
    EXPECT_LT((r.alpha - truth).cwiseAbs().maxCoeff(), 1e-4) << solver;
  }
}

}  // namespace
}  // namespace headfit
