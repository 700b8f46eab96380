#include "fitting/identifiability.h"

#include <gtest/gtest.h>

#include "fitting/fit.h"
#include "fitting/test_models.h"

namespace headfit {
namespace {

using testing::MakeTestModel;
using testing::TestModelSpec;

TEST(IdentifiabilityTest, WellPosedParamsAreIdentifiable) {
  const auto model = MakeTestModel(TestModelSpec{});
  Eigen::VectorXd truth = Eigen::VectorXd::Constant(model->NumParams(), 0.3);
  const FitResult r = FitModel(*model, model->Evaluate(truth), FitOptions{});
  for (int k = 0; k < model->NumParams(); ++k) {
    EXPECT_TRUE(r.identifiability[k].identifiable) << k;
    EXPECT_GT(r.identifiability[k].sensitivity, 0.0);
    EXPECT_GT(r.identifiability[k].std_per_unit_noise, 0.0);
    EXPECT_LT(r.identifiability[k].max_cosine, 0.99);
  }
}

TEST(IdentifiabilityTest, TargetOnZeroWeightVerticesIsFlagged) {
  TestModelSpec spec;
  spec.zero_weight_back_target = true;
  const auto model = MakeTestModel(spec);
  const int back = spec.num_params;  // the extra target
  Eigen::VectorXd truth = Eigen::VectorXd::Constant(model->NumParams(), 0.3);
  const FitResult r = FitModel(*model, model->Evaluate(truth), FitOptions{});
  EXPECT_TRUE(r.identifiability[back].HasFlag("no_weighted_support"));
  EXPECT_FALSE(r.identifiability[back].identifiable);
  // Undeterminable: it stays where it started instead of taking any value.
  EXPECT_DOUBLE_EQ(r.alpha[back], model->NeutralAlpha()[back]);
}

TEST(IdentifiabilityTest, DuplicateTargetsAreFlagged) {
  TestModelSpec spec;
  spec.duplicate_target = true;
  const auto model = MakeTestModel(spec);
  const int dup = spec.num_params;
  Eigen::VectorXd truth = Eigen::VectorXd::Constant(model->NumParams(), 0.3);
  const FitResult r = FitModel(*model, model->Evaluate(truth), FitOptions{});
  EXPECT_TRUE(r.identifiability[dup].HasFlag("near_duplicate"));
  EXPECT_TRUE(r.identifiability[0].HasFlag("near_duplicate"));
  ASSERT_EQ(r.identifiability[0].duplicates.size(), 1u);
  EXPECT_EQ(r.identifiability[0].duplicates[0], model->Params()[dup].name);
  EXPECT_TRUE(r.identifiability[1].identifiable);
}

TEST(IdentifiabilityTest, ScaleLikeParamFlaggedWhenScaleIsFree) {
  // A parameter whose target is a uniform scaling about the centroid cannot
  // be told from the pose's scale.
  const auto model = MakeTestModel(TestModelSpec{});
  std::vector<int> free{0, 1};
  const Vertices base = model->Evaluate(model->NeutralAlpha());
  const Eigen::RowVector3d centroid = base.colwise().mean();
  std::vector<Eigen::Triplet<double>> t;
  const Eigen::SparseMatrix<double> j_model = model->Jacobian(model->NeutralAlpha());
  for (Eigen::Index i = 0; i < base.rows(); ++i) {
    for (int c = 0; c < 3; ++c) {
      t.emplace_back(static_cast<int>(3 * i + c), 0, 0.1 * (base(i, c) - centroid[c]));
    }
  }
  for (Eigen::SparseMatrix<double>::InnerIterator it(j_model, 1); it; ++it) {
    t.emplace_back(static_cast<int>(it.row()), 1, it.value());
  }
  RowJacobian j(3 * base.rows(), 2);
  j.setFromTriplets(t.begin(), t.end());
  const Eigen::VectorXd omega = Eigen::VectorXd::Ones(base.rows());
  const Vertices residual = Vertices::Zero(base.rows(), 3);
  Eigen::VectorXd alpha = model->NeutralAlpha();
  alpha[0] = 0.4;
  alpha[1] = 0.4;
  const auto with_scale = AnalyseIdentifiability(*model, free, alpha, j, omega, residual, base,
                                                 true, true, FitOptions{});
  EXPECT_TRUE(with_scale[0].HasFlag("scale_ambiguous"));
  EXPECT_FALSE(with_scale[1].HasFlag("scale_ambiguous"));
  const auto without = AnalyseIdentifiability(*model, free, alpha, j, omega, residual, base, false,
                                              false, FitOptions{});
  EXPECT_TRUE(without[0].identifiable);
}

TEST(IdentifiabilityTest, ParamThatMovesLessThanTheResidualIsWeak) {
  // Two targets on the same vertices, one 1000x smaller; the residual (the
  // calibration error the fit cannot explain) is 0.5 model units rms.
  const auto model = MakeTestModel(TestModelSpec{});
  const Vertices base = model->Evaluate(model->NeutralAlpha());
  const Eigen::SparseMatrix<double> j_model = model->Jacobian(model->NeutralAlpha());
  std::vector<Eigen::Triplet<double>> t;
  for (Eigen::SparseMatrix<double>::InnerIterator it(j_model, 0); it; ++it) {
    t.emplace_back(static_cast<int>(it.row()), 0, it.value());
  }
  for (Eigen::SparseMatrix<double>::InnerIterator it(j_model, 1); it; ++it) {
    t.emplace_back(static_cast<int>(it.row()), 1, 1e-3 * it.value());
  }
  RowJacobian j(3 * base.rows(), 2);
  j.setFromTriplets(t.begin(), t.end());
  const Eigen::VectorXd omega = Eigen::VectorXd::Ones(base.rows());
  Vertices residual(base.rows(), 3);
  for (Eigen::Index i = 0; i < base.rows(); ++i) {
    residual.row(i) = 0.5 * Eigen::RowVector3d(i % 2 ? 1 : -1, (i / 2) % 2 ? 1 : -1, 0);
  }
  Eigen::VectorXd alpha = Eigen::VectorXd::Constant(model->NumParams(), 0.4);
  const auto id = AnalyseIdentifiability(*model, {0, 1}, alpha, j, omega, residual, base, false,
                                         false, FitOptions{});
  EXPECT_FALSE(id[0].HasFlag("weak")) << id[0].uncertainty;
  EXPECT_TRUE(id[0].identifiable);
  EXPECT_GT(id[1].uncertainty, 1000 * id[0].uncertainty * 0.5);
  EXPECT_TRUE(id[1].HasFlag("weak")) << id[1].uncertainty;
  EXPECT_FALSE(id[1].identifiable);
  // Without residual nothing is weak.
  const auto exact =
      AnalyseIdentifiability(*model, {0, 1}, alpha, j, omega, Vertices::Zero(base.rows(), 3), base,
                             false, false, FitOptions{});
  EXPECT_TRUE(exact[1].identifiable);
}

}  // namespace
}  // namespace headfit
