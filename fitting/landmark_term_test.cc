// The landmark term of the fit weights (fit.landmark_share, weights.h).
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <set>

#include "core/config.h"
#include "core/error.h"
#include "core/testing.h"
#include "fitting/fit.h"
#include "fitting/weights.h"

namespace headfit {
namespace {

std::unique_ptr<HeadModel> SampleModel() {
  return LoadModel(testing::SourceDir() / "sample_data/model");
}

VertexWeights WeightsWithShare(const HeadModel& model, double share,
                               const LandmarkConfidence* confidence = nullptr) {
  FitOptions options;
  options.landmark_share = share;
  const Eigen::VectorXd neutral = model.NeutralAlpha();
  const RowJacobian j = model.Jacobian(neutral);
  const Vertices base = model.Evaluate(neutral);
  return ComputeVertexWeights(model, VertexMovement({&j}, model.NumVertices()),
                              BoundingBoxSize(base).norm(), options, &base, confidence);
}

std::set<int> LandmarkVertices(const HeadModel& model) {
  std::set<int> vertices;
  for (const LandmarkBinding& b : model.Landmarks().bindings) {
    if (b.vertex >= 0) vertices.insert(b.vertex);
    if (b.face >= 0) {
      for (int c = 0; c < 3; ++c) {
        if (b.barycentric[c] > 0.0) vertices.insert(model.GetFaces()(b.face, c));
      }
    }
  }
  return vertices;
}

TEST(LandmarkTermTest, DefaultConfigTurnsItOn) {
  const FitOptions options =
      FitOptions::FromConfig(Config::Load(DefaultConfigPath(), std::nullopt, {}));
  EXPECT_GT(options.landmark_share, 0.0);
}

TEST(LandmarkTermTest, AddsItsShareOnTheLandmarkVerticesOnly) {
  const auto model = SampleModel();
  ASSERT_FALSE(model->Landmarks().bindings.empty());
  const VertexWeights plain = WeightsWithShare(*model, 0.0);
  const VertexWeights with = WeightsWithShare(*model, 10.0);
  EXPECT_EQ(plain.landmark.size(), model->NumVertices());
  EXPECT_EQ(plain.landmark.cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(with.nu.isApprox(plain.nu));
  EXPECT_TRUE(with.phi.isApprox(plain.phi));
  const std::set<int> landmark_vertices = LandmarkVertices(*model);
  for (int i = 0; i < model->NumVertices(); ++i) {
    EXPECT_NEAR(with.omega[i], plain.omega[i] + with.landmark[i], 1e-12);
    if (landmark_vertices.count(i) == 0) {
      EXPECT_EQ(with.landmark[i], 0.0) << i;
    }
  }
  // All of it lands (every landmark vertex of the sample model has nu > 0).
  EXPECT_NEAR(with.landmark.sum(), 10.0 * plain.omega.sum(), 1e-9 * plain.omega.sum());
  // A vertex-bound landmark carries at least one landmark's share.
  const double per_landmark =
      10.0 * plain.omega.sum() / static_cast<double>(model->Landmarks().bindings.size());
  for (const LandmarkBinding& b : model->Landmarks().bindings) {
    if (b.vertex >= 0) {
      EXPECT_GE(with.landmark[b.vertex], per_landmark * (1.0 - 1e-12));
    }
  }
}

TEST(LandmarkTermTest, ConfidenceScalesEachLandmarkAndUnlistedOnesGetNone) {
  const auto model = SampleModel();
  const LandmarkBinding* vertex_bound = nullptr;
  for (const LandmarkBinding& b : model->Landmarks().bindings) {
    if (b.vertex >= 0 && vertex_bound == nullptr) vertex_bound = &b;
  }
  ASSERT_NE(vertex_bound, nullptr);
  const VertexWeights full = WeightsWithShare(*model, 10.0);
  const LandmarkConfidence half = {{vertex_bound->ibug_index, 0.5}};
  const VertexWeights scaled = WeightsWithShare(*model, 10.0, &half);
  // Only the listed landmark keeps (half) its share.
  EXPECT_NEAR(scaled.landmark.sum(), 0.5 * full.landmark.sum() / model->Landmarks().bindings.size(),
              1e-9 * full.landmark.sum());
  EXPECT_GT(scaled.landmark[vertex_bound->vertex], 0.0);
  EXPECT_NEAR(LandmarkConfidenceFromReprojection(0.0, 1.0), 1.0, 1e-15);
  EXPECT_NEAR(LandmarkConfidenceFromReprojection(1.0, 1.0), std::exp(-1.0), 1e-15);
  EXPECT_EQ(LandmarkConfidenceFromReprojection(std::nan(""), 1.0), 0.0);
}

TEST(LandmarkTermTest, CheckRejectsNegativeOrNonFiniteShares) {
  FitOptions options;
  for (double bad : {-1.0, std::nan(""), HUGE_VAL}) {
    options.landmark_share = bad;
    try {
      options.Check();
      ADD_FAILURE() << "accepted " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("fit.landmark_share"), std::string::npos) << e.what();
    }
  }
}

// The purpose: C is pinned along its surface only at the landmarks; a C slid
// along the surface between them costs less parameter error when the
// landmarks carry more weight, and exact data stays exact.
TEST(LandmarkTermTest, PinsTheParametersOfCSlidBetweenTheLandmarks) {
  const auto model = SampleModel();
  const Vertices base = model->Evaluate(model->NeutralAlpha());
  const Vertices normals = VertexNormals(base, model->GetFaces());
  const std::set<int> landmark_vertices = LandmarkVertices(*model);
  std::vector<Eigen::Vector3d> landmark_points;
  for (int v : landmark_vertices) landmark_points.push_back(base.row(v).transpose());
  const double height = BoundingBoxSize(base).maxCoeff();
  double plain_error = 0.0, landmark_error = 0.0;
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> uni(0.2, 0.8);
    Eigen::VectorXd truth = model->NeutralAlpha();
    for (int k = 0; k < model->NumParams(); ++k) {
      if (model->Params()[k].fitted) truth[k] = uni(rng);
    }
    Vertices slid = model->Evaluate(truth);
    FitOptions options;
    options.estimate_pose = true;
    options.estimate_scale = true;
    if (seed == 1) {
      options.landmark_share = 10.0;
      const FitResult exact = FitModel(*model, slid, options);
      EXPECT_LT((exact.alpha - truth).cwiseAbs().maxCoeff(), 1e-4);
    }
    // A smooth 1.5 mm sliding along the surface, zero at the landmarks and
    // full beyond 3 % of the head height from them.
    const Eigen::Vector3d up = model->Frame().up.normalized();
    for (Eigen::Index i = 0; i < slid.rows(); ++i) {
      const Eigen::Vector3d n = normals.row(i).transpose().normalized();
      const Eigen::Vector3d along = up - up.dot(n) * n;
      if (along.norm() < 1e-6) continue;
      double nearest = HUGE_VAL;
      for (const Eigen::Vector3d& p : landmark_points) {
        nearest = std::min(nearest, (p - base.row(i).transpose()).norm());
      }
      const double fade = std::min(1.0, nearest / (0.03 * height));
      const double wave = std::sin(0.05 * base(i, 0) + seed) * std::cos(0.04 * base(i, 2));
      slid.row(i) += (1.5 * fade * wave * along.normalized()).transpose();
    }
    options.landmark_share = 0.0;
    plain_error += (FitModel(*model, slid, options).alpha - truth).cwiseAbs().mean();
    options.landmark_share = 10.0;
    landmark_error += (FitModel(*model, slid, options).alpha - truth).cwiseAbs().mean();
  }
  std::cout << "param_mae over 3 slid heads: landmark_share 0 " << plain_error / 3 << ", 10 "
            << landmark_error / 3 << "\n";
  EXPECT_LT(landmark_error, 0.8 * plain_error);
}

}  // namespace
}  // namespace headfit
