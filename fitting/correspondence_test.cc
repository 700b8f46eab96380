// What C is in a standalone fit (fitting/correspondence.h): the options each
// mode implies, and why dense is the standalone default.
#include "fitting/correspondence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "core/config.h"
#include "core/error.h"
#include "core/testing.h"
#include "fitting/fit.h"
#include "models/model.h"

namespace headfit {
namespace {

// The layering of the standalone fit: defaults <- mode <- --set.
FitOptions OptionsFor(Correspondence mode, const std::vector<std::string>& overrides = {}) {
  Config config = Config::Load(DefaultConfigPath(), std::nullopt, {});
  const std::string implied = CorrespondenceDefaultsYaml(mode);
  if (!implied.empty()) config.MergeYamlText(implied, "--correspondence");
  for (const std::string& assignment : overrides) config.ApplyOverride(assignment);
  return FitOptions::FromConfig(config);
}

TEST(CorrespondenceTest, ParsesBothModesAndNamesTheFlagForOthers) {
  EXPECT_EQ(ParseCorrespondence("dense"), Correspondence::kDense);
  EXPECT_EQ(ParseCorrespondence("model-free"), Correspondence::kModelFree);
  EXPECT_EQ(CorrespondenceName(Correspondence::kDense), "dense");
  EXPECT_EQ(CorrespondenceName(Correspondence::kModelFree), "model-free");
  for (const char* bad : {"", "Dense", "model_free", "sparse"}) {
    const std::string message = testing::InputErrorOf([&] { ParseCorrespondence(bad); });
    EXPECT_TRUE(testing::HasAll(message, {"--correspondence", "dense", "model-free"})) << bad;
    EXPECT_NE(message.find(std::string("'") + bad + "'"), std::string::npos) << message;
  }
}

TEST(CorrespondenceTest, DenseIsTheEuclideanFitWithoutALandmarkTerm) {
  const FitOptions defaults = OptionsFor(Correspondence::kModelFree);
  const FitOptions dense = OptionsFor(Correspondence::kDense);
  EXPECT_GT(defaults.landmark_share, 0.0);
  EXPECT_LT(defaults.tangential_weight, 1.0);
  EXPECT_EQ(dense.landmark_share, 0.0);
  EXPECT_EQ(dense.tangential_weight, 1.0);
  // The pose stays estimated (a dense C is often in a frame of its own).
  EXPECT_TRUE(dense.estimate_pose);
  EXPECT_EQ(dense.estimate_scale, defaults.estimate_scale);
  EXPECT_EQ(dense.solver, defaults.solver);
  EXPECT_NO_THROW(dense.Check());
  EXPECT_NO_THROW(CheckOptionsForCorrespondence(dense, Correspondence::kDense));
  // Model-free is configs/default.yaml unchanged: the pipeline's fit.
  EXPECT_EQ(CorrespondenceDefaultsYaml(Correspondence::kModelFree), "");
  EXPECT_EQ(defaults.landmark_share, FitOptions{}.landmark_share);
  EXPECT_EQ(defaults.tangential_weight, FitOptions{}.tangential_weight);
}

TEST(CorrespondenceTest, AnExplicitOptionWinsOverTheModesDefault) {
  const FitOptions dense = OptionsFor(
      Correspondence::kDense,
      {"fit.tangential_weight=0.5", "fit.estimate_pose=false", "fit.estimate_scale=false"});
  EXPECT_EQ(dense.tangential_weight, 0.5);
  EXPECT_FALSE(dense.estimate_pose);
  EXPECT_EQ(dense.landmark_share, 0.0);
}

TEST(CorrespondenceTest, DenseRefusesALandmarkTermFromCsOwnVertices) {
  const FitOptions dense = OptionsFor(Correspondence::kDense, {"fit.landmark_share=30"});
  const std::string message =
      testing::InputErrorOf([&] { CheckOptionsForCorrespondence(dense, Correspondence::kDense); });
  EXPECT_TRUE(testing::HasAll(message, {"fit.landmark_share", "--correspondence dense"}))
      << message;
  EXPECT_NO_THROW(CheckOptionsForCorrespondence(dense, Correspondence::kModelFree));
}

// C = T(alpha*) + 0.5 mm of Gaussian noise on every coordinate: a C whose
// vertices correspond everywhere. The dense fit must recover alpha* to the
// noise's level, and do better than the model-free assumptions, whose
// landmark term fits the noise of C's landmark vertices 30x over and whose
// tangential metric discards half of what C says.
TEST(CorrespondenceTest, DenseFitRecoversANoisyDenseCOfTheLadHead) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const auto model = LoadModel(testing::SharedDataDir() / "lad/avatar_lad.xml");
  constexpr uint64_t kSeed = 20261229;
  std::mt19937_64 rng(kSeed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Eigen::VectorXd truth_alpha = model->NeutralAlpha();
  for (int k = 0; k < model->NumParams(); ++k) {
    if (model->Params()[k].fitted) truth_alpha[k] = uniform(rng);
  }
  const Vertices truth = model->Evaluate(truth_alpha);
  const double sigma = 0.5e-3 / model->Frame().meters_per_unit;
  std::normal_distribution<double> noise(0.0, sigma);
  Vertices calibrated = truth;
  for (Eigen::Index i = 0; i < calibrated.size(); ++i) calibrated.data()[i] += noise(rng);
  const Eigen::Vector3d up = model->Frame().up.normalized();
  const Eigen::VectorXd heights = truth * up;
  const double head_height = heights.maxCoeff() - heights.minCoeff();

  struct Figures {
    double fitted_rel;  // RMS |T(alpha-hat) - T(alpha*)| / head height
    double param_mae;
  };
  const auto figures = [&](const FitResult& r) {
    double sum = 0.0;
    int fitted = 0;
    for (int k = 0; k < model->NumParams(); ++k) {
      if (!model->Params()[k].fitted) continue;
      sum += std::abs(r.alpha[k] - truth_alpha[k]);
      ++fitted;
    }
    const double rms = std::sqrt((r.fitted - truth).rowwise().squaredNorm().mean());
    return Figures{rms / head_height, sum / fitted};
  };
  const Figures dense = figures(FitModel(*model, calibrated, OptionsFor(Correspondence::kDense)));
  // irls: the landmark term's optimum as ceres finds it, in a fraction of
  // the time (fitting/README.md, "Cost").
  const Figures model_free = figures(
      FitModel(*model, calibrated, OptionsFor(Correspondence::kModelFree, {"fit.solver=irls"})));
  std::cout << "dense: T(alpha-hat) " << 100 * dense.fitted_rel << " % of the head height, "
            << "param_mae " << dense.param_mae << "; model-free: " << 100 * model_free.fitted_rel
            << " %, " << model_free.param_mae << "\n";
  EXPECT_LT(dense.fitted_rel, 0.001);
  EXPECT_LT(dense.param_mae, 0.015);
  EXPECT_LT(dense.fitted_rel, 0.5 * model_free.fitted_rel);
  EXPECT_LT(dense.param_mae, 0.5 * model_free.param_mae);
}

}  // namespace
}  // namespace headfit
