#include "calibration/triangulation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace headfit {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRigRadiusMm = 500;
// With 0.5 px noise at 500 mm and f = 1000 px one view is off ~0.25 mm;
// eight views average it down. Allow 4x that.
constexpr double kNoisyToleranceMm = 1.0;

// Cameras on a horizontal arc looking at the origin (y down, z forward).
std::vector<TriangulationView> Ring(int count, double arc_deg, bool distortion = false) {
  std::vector<TriangulationView> views;
  for (int i = 0; i < count; ++i) {
    const double angle = (-arc_deg / 2 + arc_deg * i / std::max(count - 1, 1)) * kPi / 180;
    const Eigen::Vector3d centre(kRigRadiusMm * std::sin(angle), 0,
                                 -kRigRadiusMm * std::cos(angle));
    const Eigen::Vector3d z = (-centre).normalized();
    const Eigen::Vector3d x = Eigen::Vector3d(0, 1, 0).cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d r;
    r << x.transpose(), y.transpose(), z.transpose();
    TriangulationView view;
    view.camera_from_world = MakeTransform(r, -r * centre);
    view.intrinsics.width = 640;
    view.intrinsics.height = 480;
    view.intrinsics.fx = view.intrinsics.fy = 1000;
    view.intrinsics.cx = 319.5;
    view.intrinsics.cy = 239.5;
    if (distortion) {
      view.intrinsics.k1 = -0.08;
      view.intrinsics.p1 = 0.001;
    }
    views.push_back(view);
  }
  return views;
}

Eigen::Vector2d Project(const TriangulationView& view, const Eigen::Vector3d& point) {
  const Eigen::Vector3d camera = (view.camera_from_world * point.homogeneous()).head<3>();
  return view.intrinsics.Project(camera);
}

TEST(TriangulationTest, DltIsExactWithoutNoise) {
  const auto views = Ring(3, 60, /*distortion=*/true);
  const Eigen::Vector3d truth(12, -30, 40);
  std::vector<PointObservation> observations;
  for (int v = 0; v < 3; ++v) observations.push_back({v, Project(views[v], truth), 1.0});
  const auto point = TriangulateDlt(views, observations);
  ASSERT_TRUE(point.has_value());
  EXPECT_NEAR((*point - truth).norm(), 0, 1e-6);
}

TEST(TriangulationTest, RobustWithNoiseAndOutliers) {
  const auto views = Ring(8, 100, /*distortion=*/true);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.5);
  std::uniform_real_distribution<double> box(-100, 100);
  TriangulationOptions options;
  double worst = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d truth(box(rng), box(rng), box(rng));
    std::vector<PointObservation> observations;
    for (int v = 0; v < 8; ++v) {
      Eigen::Vector2d pixel = Project(views[v], truth) + Eigen::Vector2d(noise(rng), noise(rng));
      // Two gross outliers per point (a detector latching onto the wrong
      // feature), in different views each trial.
      if (v == trial % 8 || v == (trial + 3) % 8) pixel += Eigen::Vector2d(40, -35);
      observations.push_back({v, pixel, 1.0});
    }
    const TriangulatedPoint result = TriangulateRobust(views, observations, options);
    ASSERT_TRUE(result.xyz.has_value()) << result.failure;
    worst = std::max(worst, (*result.xyz - truth).norm());
    EXPECT_EQ(result.inlier_views.size(), 6u);
    ASSERT_EQ(result.outlier_views.size(), 2u);
    EXPECT_TRUE(std::count(result.outlier_views.begin(), result.outlier_views.end(), trial % 8));
    EXPECT_LT(result.rms_reprojection_error_px, 2.0);
  }
  EXPECT_LT(worst, kNoisyToleranceMm);
}

TEST(TriangulationTest, DltAloneIsHurtByOutliers) {
  // Guards the test above: the outliers it uses do matter.
  const auto views = Ring(8, 100);
  const Eigen::Vector3d truth(10, 20, 30);
  std::vector<PointObservation> observations;
  for (int v = 0; v < 8; ++v) {
    Eigen::Vector2d pixel = Project(views[v], truth);
    if (v < 2) pixel += Eigen::Vector2d(40, -35);
    observations.push_back({v, pixel, 1.0});
  }
  EXPECT_GT((*TriangulateDlt(views, observations) - truth).norm(), 3 * kNoisyToleranceMm);
}

TEST(TriangulationTest, RefusesDegenerateInput) {
  const auto views = Ring(4, 60);
  const Eigen::Vector3d truth(0, 0, 0);
  TriangulationOptions options;
  const auto one = TriangulateRobust(views, {{0, Project(views[0], truth), 1}}, options);
  EXPECT_FALSE(one.xyz.has_value());
  EXPECT_NE(one.failure.find("1 view"), std::string::npos);

  // Two views 0.5 degrees apart: depth is unreliable.
  const auto close = Ring(2, 0.5);
  const auto narrow = TriangulateRobust(
      close, {{0, Project(close[0], truth), 1}, {1, Project(close[1], truth), 1}}, options);
  EXPECT_FALSE(narrow.xyz.has_value());
  EXPECT_NE(narrow.failure.find("angle"), std::string::npos);

  // Two views that disagree completely.
  const auto apart = TriangulateRobust(
      views,
      {{0, Project(views[0], truth), 1}, {1, Project(views[1], truth) + Eigen::Vector2d(0, 80), 1}},
      options);
  EXPECT_FALSE(apart.xyz.has_value());
}

TEST(TriangulationTest, LowConfidenceObservationsAreNotUsed) {
  const auto views = Ring(3, 60);
  const Eigen::Vector3d truth(5, 5, 5);
  std::vector<PointObservation> observations;
  for (int v = 0; v < 3; ++v) observations.push_back({v, Project(views[v], truth), 1.0});
  observations[2].weight = 0.1;  // below the default min_confidence 0.3
  observations[2].pixel += Eigen::Vector2d(3, 3);
  const TriangulatedPoint result = TriangulateRobust(views, observations, TriangulationOptions{});
  ASSERT_TRUE(result.xyz.has_value());
  EXPECT_NEAR((*result.xyz - truth).norm(), 0, 1e-6);
  EXPECT_EQ(result.inlier_views, (std::vector<int>{0, 1}));
  EXPECT_EQ(result.outlier_views, (std::vector<int>{2}));
}

TEST(TriangulationTest, OptionsCheckNamesKeys) {
  TriangulationOptions options;
  options.min_views = 1;
  EXPECT_THROW(options.Check(), std::exception);
}

}  // namespace
}  // namespace headfit
