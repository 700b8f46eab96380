#include "calibration/rigid_alignment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "core/error.h"

namespace headfit {
namespace {

constexpr double kTight = 1e-9;

Similarity MakeSimilarity(double scale, const Eigen::Vector3d& axis, double angle,
                          const Eigen::Vector3d& t) {
  Similarity s;
  s.scale = scale;
  s.rotation = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  s.translation = t;
  return s;
}

double RotationErrorDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

Eigen::Matrix3Xd RandomPoints(int n, double extent, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-extent, extent);
  Eigen::Matrix3Xd p(3, n);
  for (int j = 0; j < n; ++j) p.col(j) = Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  return p;
}

TEST(SimilarityTest, InverseAndMatrixAgree) {
  const Similarity s = MakeSimilarity(2.5, {1, 2, 3}, 0.7, {4, -5, 6});
  const Eigen::Vector3d x(0.3, -1.2, 2.0);
  EXPECT_LT((s.Inverse().Apply(s.Apply(x)) - x).norm(), kTight);
  EXPECT_LT(((s.Matrix() * x.homogeneous()).head<3>() - s.Apply(x)).norm(), kTight);
  const Vertices v = x.transpose();
  EXPECT_LT((s.Apply(v).row(0).transpose() - s.Apply(x)).norm(), kTight);
}

TEST(EstimateSimilarityTest, RecoversExactTransform) {
  std::mt19937 rng(1);
  const Eigen::Matrix3Xd src = RandomPoints(20, 100.0, &rng);
  const Similarity truth = MakeSimilarity(0.013, {0.2, 1, 0.1}, 0.9, {1, 2, -3});
  Eigen::Matrix3Xd dst(3, src.cols());
  for (int j = 0; j < src.cols(); ++j) dst.col(j) = truth.Apply(Eigen::Vector3d(src.col(j)));
  Similarity est;
  ASSERT_TRUE(EstimateSimilarity(src, dst, {}, 0.0, &est));
  EXPECT_NEAR(est.scale, truth.scale, 1e-12);
  EXPECT_LT(RotationErrorDeg(est.rotation, truth.rotation), 1e-8);
  EXPECT_LT((est.translation - truth.translation).norm(), 1e-9);
  // Fixed scale: the rotation is still exact.
  ASSERT_TRUE(EstimateSimilarity(src, dst, {}, truth.scale, &est));
  EXPECT_EQ(est.scale, truth.scale);
  EXPECT_LT(RotationErrorDeg(est.rotation, truth.rotation), 1e-8);
}

TEST(EstimateSimilarityTest, RejectsCollinearPoints) {
  Eigen::Matrix3Xd src(3, 4);
  src << 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3;
  Similarity est;
  EXPECT_FALSE(EstimateSimilarity(src, src, {}, 0.0, &est));
}

TEST(EstimateSimilarityRobustTest, IgnoresGrossOutliers) {
  std::mt19937 rng(2);
  const Eigen::Matrix3Xd src = RandomPoints(60, 80.0, &rng);
  const Similarity truth = MakeSimilarity(1.7, {1, 0, 0.3}, -0.5, {10, 0, 5});
  std::normal_distribution<double> noise(0.0, 0.2);
  Eigen::Matrix3Xd dst(3, src.cols());
  for (int j = 0; j < src.cols(); ++j) {
    dst.col(j) = truth.Apply(Eigen::Vector3d(src.col(j))) +
                 Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  // 25% outliers, displaced by about the object's size.
  for (int j = 0; j < 15; ++j) dst.col(j * 4) += Eigen::Vector3d(90, -60, 120);
  const RobustSimilarityResult r = EstimateSimilarityRobust(src, dst, 0.0, {});
  EXPECT_EQ(r.num_inliers, 45);
  for (int j = 0; j < 15; ++j) EXPECT_FALSE(r.inliers[j * 4]);
  EXPECT_NEAR(r.transform.scale / truth.scale, 1.0, 2e-3);
  EXPECT_LT(RotationErrorDeg(r.transform.rotation, truth.rotation), 0.1);
  EXPECT_LT(r.rms_inliers, 0.5);
}

TEST(EstimateSimilarityRobustTest, TooFewPairsIsAnError) {
  Eigen::Matrix3Xd two(3, 2);
  two.setRandom();
  EXPECT_THROW(EstimateSimilarityRobust(two, two, 0.0, {}), StageError);
}

TEST(TrimmedIcpTest, RefinesAPerturbedPoseOnAPointCloud) {
  // A bumpy open surface (height field), sampled densely with noise.
  const int n = 40;
  Mesh mesh;
  mesh.vertices.resize(n * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = i * 5.0, y = j * 5.0;
      mesh.vertices.row(i * n + j) << x, y, 20 * std::sin(x / 30) * std::cos(y / 25);
    }
  }
  mesh.faces.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < n; ++i) {
    for (int j = 0; j + 1 < n; ++j) {
      const int v = i * n + j;
      mesh.faces.row(f++) << v, v + n, v + 1;
      mesh.faces.row(f++) << v + 1, v + n, v + n + 1;
    }
  }
  const Similarity truth = MakeSimilarity(0.5, {0, 1, 1}, 0.3, {3, 4, 5});
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.05);
  Eigen::Matrix3Xd world(3, mesh.num_vertices());
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    world.col(v) = truth.Apply(Eigen::Vector3d(mesh.vertices.row(v))) +
                   Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  Similarity start = truth;
  start.rotation =
      Eigen::AngleAxisd(0.04, Eigen::Vector3d::UnitX()).toRotationMatrix() * truth.rotation;
  start.translation += Eigen::Vector3d(1.0, -0.5, 0.5);
  start.scale *= 1.02;
  IcpOptions options;
  const IcpResult r =
      TrimmedIcp(mesh, world, Eigen::Matrix3Xd(3, 0), Eigen::Matrix3Xd(3, 0), start, 0.0, options);
  std::cout << "icp iterations " << r.iterations << " scale " << r.transform.scale / truth.scale
            << " rot " << RotationErrorDeg(r.transform.rotation, truth.rotation) << "\n";
  EXPECT_GT(r.iterations, 1);
  EXPECT_NEAR(r.transform.scale / truth.scale, 1.0, 1e-3);
  EXPECT_LT(RotationErrorDeg(r.transform.rotation, truth.rotation), 0.05);
  EXPECT_LT(r.iterations, options.iterations);  // converged
  EXPECT_LT(r.rms_points, 0.15);
}

}  // namespace
}  // namespace headfit
