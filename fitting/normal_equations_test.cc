#include "fitting/normal_equations.h"

#include <gtest/gtest.h>

#include <random>

#include "fitting/solvers.h"
#include "fitting/test_models.h"

namespace headfit {
namespace {

// Straightforward dense reference: h = sum_i A_i^T (u_i I - s_i r_i r_i^T) A_i,
// g = sum_i u_i A_i^T r_i, A_i = [J_i | [q_i]x, -I, -q_i].
void DenseReference(const RowJacobian& jacobian, const Vertices& r, const Eigen::VectorXd& u,
                    const Vertices& lever, int pose_dims, const Eigen::VectorXd* radial,
                    Eigen::MatrixXd* h, Eigen::VectorXd* g) {
  const int kf = static_cast<int>(jacobian.cols());
  const int n = kf + pose_dims;
  h->setZero(n, n);
  g->setZero(n);
  const Eigen::MatrixXd dense(jacobian);
  for (Eigen::Index i = 0; i < r.rows(); ++i) {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3, n);
    a.leftCols(kf) = dense.middleRows(3 * i, 3);
    if (pose_dims > 0) {
      const Eigen::Vector3d q = lever.row(i).transpose();
      Eigen::Matrix3d cross;
      cross << 0.0, -q.z(), q.y(), q.z(), 0.0, -q.x(), -q.y(), q.x(), 0.0;
      a.block(0, kf, 3, 3) = cross;
      a.block(0, kf + 3, 3, 3) = -Eigen::Matrix3d::Identity();
      if (pose_dims == 7) a.col(kf + 6) = -q;
    }
    const Eigen::Vector3d ri = r.row(i).transpose();
    Eigen::Matrix3d w = u[i] * Eigen::Matrix3d::Identity();
    if (radial != nullptr) w -= (*radial)[i] * ri * ri.transpose();
    *h += a.transpose() * w * a;
    *g += u[i] * a.transpose() * ri;
  }
}

void ExpectMatchesReference(const RowJacobian& jacobian, bool expect_cached) {
  const int nv = static_cast<int>(jacobian.rows() / 3);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  Vertices r(nv, 3), lever(nv, 3);
  Eigen::VectorXd u(nv), radial(nv);
  for (int i = 0; i < nv; ++i) {
    for (int c = 0; c < 3; ++c) {
      r(i, c) = normal(rng);
      lever(i, c) = 50.0 * normal(rng);
    }
    u[i] = i % 17 == 0 ? 0.0 : std::abs(normal(rng));  // some vertices without weight
    radial[i] = u[i] / r.row(i).squaredNorm();
  }
  const NormalEquationBuilder builder(jacobian);
  EXPECT_EQ(builder.Cached(), expect_cached);
  for (int pose_dims : {0, 6, 7}) {
    for (bool newton : {false, true}) {
      Eigen::MatrixXd h, h_ref;
      Eigen::VectorXd g, g_ref;
      builder.Build(r, u, lever, pose_dims, &h, &g, newton ? &radial : nullptr);
      DenseReference(jacobian, r, u, lever, pose_dims, newton ? &radial : nullptr, &h_ref, &g_ref);
      const double scale = h_ref.cwiseAbs().maxCoeff();
      EXPECT_LT((h - h_ref).cwiseAbs().maxCoeff(), 1e-12 * scale)
          << "pose " << pose_dims << " newton " << newton;
      EXPECT_LT((g - g_ref).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + g_ref.cwiseAbs().maxCoeff()))
          << "pose " << pose_dims << " newton " << newton;
      EXPECT_EQ((h - h.transpose()).cwiseAbs().maxCoeff(), 0.0);
    }
  }
}

TEST(NormalEquationsTest, SparseMorphJacobianMatchesDenseReference) {
  testing::TestModelSpec spec;
  spec.num_params = 20;
  const auto model = testing::MakeTestModel(spec);
  std::vector<int> free(static_cast<size_t>(model->NumParams()));
  for (int k = 0; k < model->NumParams(); ++k) free[k] = k;
  const RowJacobian j = FreeColumns(model->Jacobian(model->NeutralAlpha()), free);
  const NormalEquationBuilder builder(j);
  // Localised targets: far fewer parameter patterns than vertices.
  EXPECT_LT(builder.NumGroups(), model->NumVertices() / 4);
  ExpectMatchesReference(j, /*expect_cached=*/true);
}

TEST(NormalEquationsTest, DenseJacobianUsesTheUncachedPathAndMatches) {
  // A dense linearisation with many columns (black box): the per-vertex
  // products would be ~K/6 times the Jacobian, so they are formed on the fly.
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  Eigen::MatrixXd dense(3 * 700, 120);
  for (Eigen::Index i = 0; i < dense.rows(); ++i) {
    for (Eigen::Index k = 0; k < dense.cols(); ++k) dense(i, k) = uni(rng);
  }
  ExpectMatchesReference(RowJacobian(dense.sparseView()), /*expect_cached=*/false);
}

TEST(NormalEquationsTest, FreeColumnsSelectsAndKeepsOrder) {
  Eigen::MatrixXd dense(6, 4);
  dense << 1, 0, 2, 0,  //
      0, 3, 0, 4,       //
      5, 6, 0, 0,       //
      0, 0, 7, 8,       //
      9, 0, 0, 1,       //
      0, 2, 3, 0;
  const Eigen::SparseMatrix<double> j = dense.sparseView();
  const RowJacobian selected = FreeColumns(j, {0, 2, 3});
  const Eigen::MatrixXd expected = dense(Eigen::all, std::vector<int>{0, 2, 3});
  EXPECT_EQ((Eigen::MatrixXd(selected) - expected).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(selected.isCompressed());
  // Any order of the list works (the fit's list is increasing).
  const RowJacobian swapped = FreeColumns(j, {3, 0});
  EXPECT_EQ(
      (Eigen::MatrixXd(swapped) - dense(Eigen::all, std::vector<int>{3, 0})).cwiseAbs().maxCoeff(),
      0.0);
}

}  // namespace
}  // namespace headfit
