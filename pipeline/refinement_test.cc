#include "pipeline/refinement.h"

#include <gtest/gtest.h>

#include "calibration/calibrate_test_scene.h"
#include "core/error.h"
#include "pipeline/scene_model_testing.h"

namespace headfit {
namespace {

struct Fixture {
  test_scene::Scene scene = test_scene::MakeScene(/*deform=*/true, 3000, 11);
  test_scene::SceneModel model{scene};
  CalibrateOptions calibrate;
  FitOptions fit;
  FitResult first;

  Fixture() {
    scene.input.model_height = 210.0;
    first = FitModel(model, Calibrate(scene.input, calibrate).calibrated.vertices, fit);
  }
};

const Eigen::Vector2d kTruth(0.5, 0.5);

TEST(RefinementTest, ZeroRoundsKeepTheFit) {
  Fixture f;
  RefineOptions refine;
  refine.rounds = 0;
  FitResult result = f.first;
  const RefinementSummary summary =
      Refine(f.model, f.scene.input, f.calibrate, f.fit, nullptr, refine, &result);
  ASSERT_TRUE(summary.skipped);
  EXPECT_EQ(*summary.skipped, "fit.refine_rounds is 0");
  EXPECT_FALSE(summary.landmark_trust);
  ASSERT_EQ(summary.rounds.size(), 1u);
  EXPECT_EQ(summary.rounds[0].alpha, f.first.alpha);
  EXPECT_EQ(result.alpha, f.first.alpha);
  EXPECT_EQ(summary.refined.num_vertices(), 0);
}

// Landmarks trusted less than refine_min_landmark_trust would not hold the
// template's face: no round runs, and the measured trust is recorded.
TEST(RefinementTest, UntrustedLandmarksSkipTheRounds) {
  Fixture f;
  RefineOptions refine;
  refine.min_landmark_trust = 1.0;  // the scene's 0.5 px landmark noise is below it
  FitResult result = f.first;
  const RefinementSummary summary =
      Refine(f.model, f.scene.input, f.calibrate, f.fit, nullptr, refine, &result);
  ASSERT_TRUE(summary.skipped);
  EXPECT_NE(summary.skipped->find("fit.refine_min_landmark_trust"), std::string::npos);
  ASSERT_TRUE(summary.landmark_trust);
  EXPECT_GT(*summary.landmark_trust, 0.0);
  EXPECT_LT(*summary.landmark_trust, 1.0);
  EXPECT_EQ(result.alpha, f.first.alpha);
}

// The rounds are a fixed-point iteration: they keep the parameters near the
// truth, each round but the last moves T(alpha) by more than the tolerance,
// and the refined mesh keeps O's topology.
TEST(RefinementTest, RoundsKeepTheParametersAndStopWhenTheTemplateSettles) {
  Fixture f;
  const double first_error = (f.first.alpha - kTruth).cwiseAbs().maxCoeff();
  ASSERT_LT(first_error, 0.05) << f.first.alpha.transpose();
  RefineOptions refine;
  refine.rounds = 3;
  // The landmarks' weights as given (trust 1): the scene's triangulated
  // landmarks carry 3D noise and two gross outliers, which the default
  // noise scale would distrust.
  CalibrateOptions calibrate = f.calibrate;
  calibrate.landmark_noise_px = 0.0;
  FitResult result = f.first;
  const RefinementSummary summary =
      Refine(f.model, f.scene.input, RefinementCalibrateOptions(calibrate, refine), f.fit, nullptr,
             refine, &result);
  ASSERT_FALSE(summary.skipped) << *summary.skipped;
  ASSERT_GE(summary.rounds.size(), 2u);
  ASSERT_LE(summary.rounds.size(), 4u);
  for (size_t r = 1; r + 1 < summary.rounds.size(); ++r) {
    EXPECT_GT(summary.rounds[r].fitted_rms_change_rel_height, refine.tolerance) << r;
  }
  const RefinementRound& last = summary.rounds.back();
  EXPECT_TRUE(last.round == refine.rounds || last.fitted_rms_change_rel_height <= refine.tolerance);
  EXPECT_EQ(result.alpha, last.alpha);
  EXPECT_LT((result.alpha - kTruth).cwiseAbs().maxCoeff(), first_error + 0.01)
      << result.alpha.transpose();
  EXPECT_EQ(summary.refined.faces, f.scene.base.faces);

  const nlohmann::json json = RefinementJson(summary, f.model);
  EXPECT_EQ(json["format"], "headfit-refine/1");
  EXPECT_EQ(json["rounds"].size(), summary.rounds.size());
  EXPECT_FALSE(json["rounds"][0].contains("warnings"));
  EXPECT_TRUE(json["rounds"][1].contains("fitted_rms_change_rel_height"));
  EXPECT_EQ(json["parameter_names"], nlohmann::json({"deform", "width"}));

  // With no tolerance every round runs.
  refine.tolerance = 0.0;
  result = f.first;
  EXPECT_EQ(Refine(f.model, f.scene.input, RefinementCalibrateOptions(calibrate, refine), f.fit,
                   nullptr, refine, &result)
                .rounds.size(),
            4u);
}

TEST(RefinementTest, CalibrateOptionsKeepTheScheduleTail) {
  CalibrateOptions calibrate;
  RefineOptions refine;
  refine.levels = 3;
  refine.iterations_per_level = 2;
  const std::vector<double> full = calibrate.nonrigid.displacement_stiffness_schedule;
  const CalibrateOptions options = RefinementCalibrateOptions(calibrate, refine);
  EXPECT_EQ(options.nonrigid.displacement_stiffness_schedule,
            std::vector<double>(full.end() - 3, full.end()));
  EXPECT_EQ(options.nonrigid.iterations_per_level, 2);
  refine.levels = 50;  // longer than the schedule: all of it
  EXPECT_EQ(RefinementCalibrateOptions(calibrate, refine).nonrigid.displacement_stiffness_schedule,
            full);
  refine.rounds = 11;
  EXPECT_THROW(refine.Check(), InputError);
}

}  // namespace
}  // namespace headfit
