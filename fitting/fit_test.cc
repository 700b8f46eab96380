#include "fitting/fit.h"

#include <gtest/gtest.h>

#include <random>

#include "core/config.h"
#include "core/error.h"
#include "fitting/test_models.h"

namespace headfit {
namespace {

using testing::MakeTestModel;
using testing::TestModelSpec;

constexpr double kExactTolerance = 1e-4;  // max |alpha - alpha*|, the bound

Eigen::VectorXd RandomAlpha(int k, uint32_t seed, double bound_share = 0.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  Eigen::VectorXd a(k);
  for (int i = 0; i < k; ++i) {
    const double u = uni(rng);
    a[i] = u < bound_share / 2 ? 0.0 : (u < bound_share ? 1.0 : uni(rng));
  }
  return a;
}

double MaxError(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

// `vertices` with i.i.d. Gaussian noise of `sigma` on every coordinate.
Vertices WithNoise(Vertices vertices, double sigma, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, sigma);
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    for (int k = 0; k < 3; ++k) vertices(i, k) += normal(rng);
  }
  return vertices;
}

TEST(FitTest, ExactRecoveryLinearAllSolversOfIrlsFamily) {
  const auto model = MakeTestModel(TestModelSpec{});
  for (const std::string solver : {"ceres", "irls"}) {
    for (uint32_t seed = 1; seed <= 3; ++seed) {
      const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), seed);
      FitOptions options;
      options.solver = solver;
      const FitResult r = FitModel(*model, model->Evaluate(truth), options);
      EXPECT_LT(MaxError(r.alpha, truth), kExactTolerance) << solver << " seed " << seed;
      EXPECT_LT(r.loss, 1e-6);
      EXPECT_EQ(r.solver, solver);
      EXPECT_GT(r.model_evaluations, 0);
    }
  }
}

TEST(FitTest, ExactRecoveryWithParametersOnBounds) {
  const auto model = MakeTestModel(TestModelSpec{});
  const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 11, 0.6);
  ASSERT_TRUE((truth.array() == 0.0).any() && (truth.array() == 1.0).any());
  for (const std::string solver : {"ceres", "irls"}) {
    FitOptions options;
    options.solver = solver;
    const FitResult r = FitModel(*model, model->Evaluate(truth), options);
    EXPECT_LT(MaxError(r.alpha, truth), kExactTolerance) << solver;
    EXPECT_TRUE((r.alpha.array() >= 0.0).all() && (r.alpha.array() <= 1.0).all());
  }
}

TEST(FitTest, TargetOutsideTheBoxIsClampedToTheBounds) {
  // C beyond alpha = 1 along one parameter: the bounded optimum sits on the bound.
  const auto model = MakeTestModel(TestModelSpec{});
  Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 4);
  truth[1] = 1.0;
  Eigen::VectorXd beyond = truth;
  beyond[1] = 0.9;
  // Extrapolate the model linearly to alpha_1 = 1.3.
  const Vertices c =
      model->Evaluate(truth) + 3.0 * (model->Evaluate(truth) - model->Evaluate(beyond));
  FitOptions options;
  const FitResult r = FitModel(*model, c, options);
  EXPECT_DOUBLE_EQ(r.alpha[1], 1.0);
  EXPECT_TRUE(r.identifiability[1].HasFlag("at_bound"));
}

TEST(FitTest, ExactRecoveryPiecewiseLinear) {
  TestModelSpec spec;
  spec.kind = TestModelSpec::Kind::kPiecewise;
  const auto model = MakeTestModel(spec);
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 20 + seed);
    FitOptions options;
    const FitResult r = FitModel(*model, model->Evaluate(truth), options);
    EXPECT_LT(MaxError(r.alpha, truth), kExactTolerance)
        << "seed " << seed << " " << r.termination << " loss " << r.loss << "\n"
        << r.alpha.transpose() << "\n"
        << truth.transpose() << "\n"
        << model->NeutralAlpha().transpose();
    EXPECT_GT(r.jacobian_evaluations, 0);  // kinks crossed -> re-linearised
  }
}

TEST(FitTest, BoundedErrorUnderVertexNoise) {
  const auto model = MakeTestModel(TestModelSpec{});
  const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 7);
  const double sigma = 0.2;  // model units; heads are ~200 tall, targets ~5-15
  const Vertices c = WithNoise(model->Evaluate(truth), sigma, 3);
  FitOptions options;
  const FitResult r = FitModel(*model, c, options);
  for (int k = 0; k < model->NumParams(); ++k) {
    const auto& id = r.identifiability[k];
    ASSERT_GE(id.uncertainty, 0.0);
    // The L1-type estimator is a little less efficient than least squares:
    // allow 5 reported standard deviations.
    EXPECT_LT(std::abs(r.alpha[k] - truth[k]), 5.0 * id.uncertainty + 1e-3) << "param " << k;
  }
  EXPECT_LT(MaxError(r.alpha, truth), 0.05);
  EXPECT_NEAR(r.identifiability[0].uncertainty / r.identifiability[0].std_per_unit_noise, sigma,
              0.2 * sigma);
}

TEST(FitTest, RecoversAlphaUnderRandomSimilarityWithPose) {
  const auto model = MakeTestModel(TestModelSpec{});
  const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 9);
  for (const bool with_scale : {false, true}) {
    FitPose pose;
    pose.rotation =
        Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 1.0, -0.2).normalized()).toRotationMatrix();
    pose.translation << 12.0, -30.0, 5.0;
    pose.scale = with_scale ? 1.15 : 1.0;
    const Vertices c = pose.Apply(model->Evaluate(truth));
    for (const std::string solver : {"ceres", "irls"}) {
      FitOptions options;
      options.solver = solver;
      options.estimate_pose = true;
      options.estimate_scale = with_scale;
      const FitResult r = FitModel(*model, c, options);
      EXPECT_LT(MaxError(r.alpha, truth), 1e-4) << solver << " scale " << with_scale;
      // The estimated pose maps C back onto the model frame.
      EXPECT_NEAR(r.pose.scale * pose.scale, 1.0, 1e-6);
      EXPECT_LT(r.residuals.maxCoeff(), 1e-4);
    }
  }
}

TEST(FitTest, GradientDescentAndCeresReachTheSameOptimum) {
  TestModelSpec spec;
  spec.num_params = 6;
  const auto model = MakeTestModel(spec);
  const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 13);
  const Vertices c = WithNoise(model->Evaluate(truth), 0.5, 1);
  FitOptions options;
  const FitResult ceres = FitModel(*model, c, options);
  options.solver = "irls";
  const FitResult irls = FitModel(*model, c, options);
  options.solver = "gd";
  options.gd_max_iterations = 5000;
  const FitResult gd = FitModel(*model, c, options);
  EXPECT_LT(std::abs(gd.loss - ceres.loss) / ceres.loss, 1e-5);
  EXPECT_LT(std::abs(irls.loss - ceres.loss) / ceres.loss, 1e-9);
  EXPECT_LT(MaxError(gd.alpha, ceres.alpha), 2e-3);
  EXPECT_LT(MaxError(irls.alpha, ceres.alpha), 1e-5);
  // Neither is worse than the other by more than the tolerance: the same optimum.
  EXPECT_LE(ceres.loss, gd.loss * (1.0 + 1e-9));
}

TEST(FitTest, BlackBoxRecoveredWithReportedCallCount) {
  TestModelSpec spec;
  spec.kind = TestModelSpec::Kind::kBlackBox;
  const auto model = MakeTestModel(spec);
  ASSERT_FALSE(model->HasJacobian());
  const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 17);
  const Vertices c = model->Evaluate(truth);
  const int64_t before = model->EvaluationCount();
  FitOptions options;
  const FitResult r = FitModel(*model, c, options);
  EXPECT_LT(MaxError(r.alpha, truth), kExactTolerance);
  EXPECT_EQ(r.model_evaluations, model->EvaluationCount() - before);
  // At least the K + 1 probes, and far fewer calls than the budget.
  EXPECT_GT(r.model_evaluations, model->NumParams() + 1);
  EXPECT_LT(r.model_evaluations, 10 * (model->NumParams() + 1));
}

// The refinement's rounds start each fit from the last alpha: the same F
// (phi and metric at neutral), so the same optimum, in fewer solver
// iterations. (A black box pays K probes at the start for them: the shipped
// one's round 30 calls against 40, this test model's 77 against 64.)
TEST(FitTest, WarmStartReachesTheColdOptimumInFewerCalls) {
  for (const auto kind : {TestModelSpec::Kind::kLinear, TestModelSpec::Kind::kBlackBox}) {
    TestModelSpec spec;
    spec.kind = kind;
    const auto model = MakeTestModel(spec);
    const Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 23);
    const Vertices c = WithNoise(model->Evaluate(truth), 0.3, 3);
    // One Euclidean pass without the landmark term: the warm start's gain,
    // not the second pass's fixed cost.
    FitOptions options;
    options.tangential_weight = 1.0;
    options.landmark_share = 0.0;
    options.estimate_scale = false;
    const FitResult cold = FitModel(*model, c, options);
    // Near the optimum, as the last round's alpha is.
    Eigen::VectorXd start = cold.alpha;
    for (int k = 0; k < start.size(); ++k) start[k] += k % 2 ? 0.03 : -0.03;
    const FitResult warm = FitModel(*model, c, options, nullptr, &start);
    const char* name = kind == TestModelSpec::Kind::kLinear ? "linear" : "black box";
    EXPECT_LT(MaxError(warm.alpha, cold.alpha), 2e-4) << name;
    EXPECT_LT(std::abs(warm.loss - cold.loss) / cold.loss, 1e-5) << name;
    EXPECT_EQ(warm.weights.omega, cold.weights.omega) << name;
    EXPECT_LT(warm.iterations, cold.iterations) << name;
  }
}

TEST(FitTest, WarmStartKeepsUnfittedParametersNeutral) {
  TestModelSpec spec;
  spec.fixed_param = true;
  const auto model = MakeTestModel(spec);
  const int fixed = model->NumParams() - 1;
  Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 5);
  truth[fixed] = model->NeutralAlpha()[fixed];
  Eigen::VectorXd start = Eigen::VectorXd::Constant(model->NumParams(), 0.9);
  start[0] = 1.7;  // clamped to the box
  const FitResult r = FitModel(*model, model->Evaluate(truth), FitOptions{}, nullptr, &start);
  EXPECT_EQ(r.alpha[fixed], model->NeutralAlpha()[fixed]);
  EXPECT_LT(MaxError(r.alpha, truth), kExactTolerance);
  const Eigen::VectorXd short_start = Eigen::VectorXd::Zero(2);
  EXPECT_THROW(FitModel(*model, model->Evaluate(truth), FitOptions{}, nullptr, &short_start),
               InputError);
}

// A black box whose output steps: the wrapped generator sees alpha rounded
// to multiples of `quantum` (a generator that reads its parameters with few
// digits, or that does not move below some step).
class QuantisedModel : public ForwardingModel {
 public:
  QuantisedModel(const HeadModel& model, double quantum)
      : ForwardingModel(model), quantum_(quantum) {}

 protected:
  Vertices DoEvaluate(const Eigen::VectorXd& alpha) const override {
    return inner().Evaluate((alpha / quantum_).array().round() * quantum_);
  }

 private:
  double quantum_;
};

// Rejected steps near the optimum used to re-probe the same point over and
// over (the same Jacobian, the same rejected step) until the call budget ran
// out: 5000 generator calls, 170 s for the shipped black box's refit.
TEST(FitTest, BlackBoxWithSteppedOutputStopsNearTheOptimum) {
  TestModelSpec spec;
  spec.kind = TestModelSpec::Kind::kBlackBox;
  const auto inner = MakeTestModel(spec);
  const QuantisedModel model(*inner, 2e-3);
  const Eigen::VectorXd truth = RandomAlpha(model.NumParams(), 29);
  const Vertices c = WithNoise(inner->Evaluate(truth), 0.2, 4);
  // The black box's stepped output on its own: one Euclidean pass, no scale
  // (the second, tangential pass and the scale would meet the steps again).
  FitOptions options;
  options.estimate_scale = false;
  options.tangential_weight = 1.0;
  options.landmark_share = 0.0;
  const FitResult r = FitModel(model, c, options);
  EXPECT_LT(r.model_evaluations, 20 * (model.NumParams() + 1)) << r.termination;
  EXPECT_LT(MaxError(r.alpha, truth), 0.02);
}

TEST(FitTest, NonFittedParameterStaysNeutral) {
  TestModelSpec spec;
  spec.fixed_param = true;
  const auto model = MakeTestModel(spec);
  const int fixed = model->NumParams() - 1;
  ASSERT_FALSE(model->Params()[fixed].fitted);
  Eigen::VectorXd truth = RandomAlpha(model->NumParams(), 2);
  truth[fixed] = model->NeutralAlpha()[fixed];
  const FitResult r = FitModel(*model, model->Evaluate(truth), FitOptions{});
  EXPECT_EQ(r.alpha[fixed], model->NeutralAlpha()[fixed]);
  EXPECT_LT(MaxError(r.alpha, truth), kExactTolerance);
  EXPECT_TRUE(r.identifiability[fixed].HasFlag("not_fitted"));
}

TEST(FitTest, RejectsWrongVertexCount) {
  const auto model = MakeTestModel(TestModelSpec{});
  EXPECT_THROW(FitModel(*model, Vertices::Zero(3, 3), FitOptions{}), InputError);
}

TEST(FitOptionsTest, CheckNamesTheKey) {
  FitOptions options;
  options.solver = "newton";
  try {
    options.Check();
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fit.solver"), std::string::npos);
  }
  options = FitOptions{};
  options.estimate_pose = false;
  options.estimate_scale = true;
  EXPECT_THROW(options.Check(), InputError);
}

// FitOptions{} (the benchmark's, these tests') is what `headfit run` uses.
TEST(FitOptionsTest, DefaultConfigMatchesStructDefaults) {
  const Config config = Config::Load(DefaultConfigPath(), std::nullopt, {});
  EXPECT_EQ(FitOptions::Schema().Values(FitOptions::FromConfig(config)),
            FitOptions::Schema().Values(FitOptions{}));
}

}  // namespace
}  // namespace headfit
