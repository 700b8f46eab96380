// The fit on the real models: the repository's sample morph model and the
// LAD reference head from ../shared/data.
#include <gtest/gtest.h>

#include <random>

#include "core/testing.h"
#include "fitting/fit.h"
#include "fitting/fit_outputs.h"
#include "models/model.h"

namespace headfit {
namespace {

constexpr double kExactTolerance = 1e-4;

Eigen::VectorXd RandomFittedAlpha(const HeadModel& model, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Eigen::VectorXd alpha = model.NeutralAlpha();
  for (int k = 0; k < model.NumParams(); ++k) {
    if (model.Params()[k].fitted) alpha[k] = uni(rng);
  }
  return alpha;
}

// Largest error over the parameters the data can determine; the others
// must be flagged, not silently returned.
double MaxIdentifiableError(const HeadModel& model, const FitResult& r,
                            const Eigen::VectorXd& truth, int* flagged) {
  double worst = 0.0;
  *flagged = 0;
  for (int k = 0; k < model.NumParams(); ++k) {
    if (!model.Params()[k].fitted) continue;
    if (!r.identifiability[k].identifiable) {
      ++*flagged;
      continue;
    }
    worst = std::max(worst, std::abs(r.alpha[k] - truth[k]));
  }
  return worst;
}

TEST(RealModelsTest, ExactRecoveryOnSampleModel) {
  const auto model = LoadModel(testing::SourceDir() / "sample_data/model");
  for (const std::string solver : {"ceres", "irls"}) {
    for (uint32_t seed = 1; seed <= 2; ++seed) {
      const Eigen::VectorXd truth = RandomFittedAlpha(*model, seed);
      FitOptions options;
      options.solver = solver;
      const FitResult r = FitModel(*model, model->Evaluate(truth), options);
      int flagged = 0;
      EXPECT_LT(MaxIdentifiableError(*model, r, truth, &flagged), kExactTolerance)
          << solver << " seed " << seed << " (" << r.termination << ")";
      EXPECT_EQ(flagged, 0);
    }
  }
}

TEST(RealModelsTest, ExactRecoveryOnLadHead) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const auto model = LoadModel(testing::SharedDataDir() / "lad/avatar_lad.xml");
  for (uint32_t seed = 1; seed <= 2; ++seed) {
    const Eigen::VectorXd truth = RandomFittedAlpha(*model, seed);
    const FitResult r = FitModel(*model, model->Evaluate(truth), FitOptions{});
    int flagged = 0;
    EXPECT_LT(MaxIdentifiableError(*model, r, truth, &flagged), kExactTolerance)
        << "seed " << seed << " (" << r.termination << ")";
    // Flagged parameters are reported, not hidden; they must be few.
    EXPECT_LE(flagged, model->NumParams() / 4);
    EXPECT_LT(r.loss, 1e-3 * r.weights.omega.sum());
  }
}

TEST(RealModelsTest, LadOutputsIncludeArchetype) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  const auto model = LoadModel(testing::SharedDataDir() / "lad/avatar_lad.xml");
  const Eigen::VectorXd truth = RandomFittedAlpha(*model, 5);
  const FitResult r = FitModel(*model, model->Evaluate(truth), FitOptions{});
  const auto dir = testing::MakeTempDir("fit_lad_outputs");
  WriteFitOutputs(dir, *model, r);
  EXPECT_TRUE(std::filesystem::exists(dir / "archetype.xml"));
  EXPECT_TRUE(std::filesystem::exists(dir / "params.json"));
}

}  // namespace
}  // namespace headfit
