#include "pipeline/refinement.h"

#include <gtest/gtest.h>

#include "calibration/calibrate_test_scene.h"
#include "core/error.h"

namespace headfit {
namespace {

// A two-parameter morph model over the calibrate tests' head: parameter 0
// adds the scene's smooth deformation (2 alpha_0 of it; the scene's truth is
// alpha_0 = 0.5), parameter 1 widens the head about its centre (neutral 0.5).
class SceneModel : public HeadModel {
 public:
  explicit SceneModel(const test_scene::Scene& scene)
      : base_(scene.base), landmarks_(scene.input.landmark_map) {
    deform_ = scene.truth_model.vertices - scene.base.vertices;
    widen_ = Vertices::Zero(base_.num_vertices(), 3);
    widen_.col(0) = 0.2 * base_.vertices.col(0);
    params_ = {{"deform", "deform", "deform", 0.0, 1.0, 0.0, true},
               {"width", "width", "width", 0.0, 1.0, 0.5, true}};
  }
  std::string Kind() const override { return "morph"; }
  std::string Name() const override { return "scene"; }
  std::filesystem::path Source() const override { return "scene"; }
  const std::vector<ParamInfo>& Params() const override { return params_; }
  int NumVertices() const override { return base_.num_vertices(); }
  const Faces& GetFaces() const override { return base_.faces; }
  bool HasJacobian() const override { return true; }
  Eigen::SparseMatrix<double> Jacobian(const Eigen::VectorXd&) const override {
    Eigen::SparseMatrix<double> jacobian(3 * NumVertices(), 2);
    std::vector<Eigen::Triplet<double>> entries;
    for (int i = 0; i < NumVertices(); ++i) {
      for (int c = 0; c < 3; ++c) {
        entries.emplace_back(3 * i + c, 0, 2.0 * deform_(i, c));
        if (widen_(i, c) != 0.0) entries.emplace_back(3 * i + c, 1, widen_(i, c));
      }
    }
    jacobian.setFromTriplets(entries.begin(), entries.end());
    return jacobian;
  }
  const LandmarkMap& Landmarks() const override { return landmarks_; }
  const Eigen::VectorXd& Importance() const override { return importance_; }
  const ModelFrame& Frame() const override { return frame_; }

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override {
    return base_.vertices + 2.0 * alpha[0] * deform_ + (alpha[1] - 0.5) * widen_;
  }

 private:
  Mesh base_;
  LandmarkMap landmarks_;
  Vertices deform_, widen_;
  std::vector<ParamInfo> params_;
  Eigen::VectorXd importance_;
  ModelFrame frame_;
};

struct Fixture {
  test_scene::Scene scene = test_scene::MakeScene(/*deform=*/true, 3000, 11);
  SceneModel model{scene};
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
