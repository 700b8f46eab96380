#include "calibration/nonrigid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "core/error.h"

namespace headfit {
namespace {

constexpr double kCoveredRmse = 0.005;

// A square grid of n x n vertices with side `size` in the z = 0 plane.
Mesh Grid(int n, double size) {
  Mesh mesh;
  mesh.vertices.resize(n * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j)
      mesh.vertices.row(i * n + j) << i * size / (n - 1), j * size / (n - 1), 0;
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
  return mesh;
}

// A smooth bump of 4% of the size and a gentle wave, along the normal only
// (sliding within a plane is invisible to point data).
Eigen::Vector3d Deform(const Eigen::Vector3d& p, double size) {
  const double u = p.x() / size, v = p.y() / size;
  return p + size * Eigen::Vector3d(
                        0, 0,
                        0.04 * std::exp(-8 * ((u - 0.5) * (u - 0.5) + (v - 0.5) * (v - 0.5))) +
                            0.01 * std::sin(3 * v + 2 * u));
}

TEST(FlippedFaceFractionTest, CountsMirroredFaces) {
  const Mesh mesh = Grid(5, 1.0);
  EXPECT_EQ(FlippedFaceFraction(mesh.vertices, mesh.vertices, mesh.faces), 0.0);
  Vertices mirrored = mesh.vertices;
  mirrored.col(0) *= -1;
  EXPECT_EQ(FlippedFaceFraction(mesh.vertices, mirrored, mesh.faces), 1.0);
}

// Both parametrisations must pass the same behavioural tests.
class NonrigidTest : public ::testing::TestWithParam<std::string> {
 protected:
  NonrigidOptions Options() const {
    NonrigidOptions options;
    options.deformation = GetParam();
    return options;
  }
};

TEST_P(NonrigidTest, FollowsDenseNoisyPointsAndStaysSmoothInAHole) {
  const double size = 100.0;
  const Mesh mesh = Grid(31, size);
  Vertices truth(mesh.num_vertices(), 3);
  for (int v = 0; v < mesh.num_vertices(); ++v) truth.row(v) = Deform(mesh.vertices.row(v), size);

  // Noisy samples of the deformed surface, except inside a disk (a region
  // without data), plus outliers floating 20% of the size away.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::normal_distribution<double> noise(0, 0.001 * size);
  const Eigen::Vector2d hole(0.7 * size, 0.3 * size);
  const double hole_radius = 0.12 * size;
  std::vector<Eigen::Vector3d> samples;
  while (samples.size() < 4000) {
    const Eigen::Vector3d p(uniform(rng) * size, uniform(rng) * size, 0);
    if ((p.head<2>() - hole).norm() < hole_radius) continue;
    samples.push_back(Deform(p, size) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
  }
  for (int k = 0; k < 200; ++k) {
    samples.push_back(Eigen::Vector3d(uniform(rng) * size, uniform(rng) * size, 0.2 * size));
  }
  NonrigidData data;
  data.points.resize(3, samples.size());
  for (size_t j = 0; j < samples.size(); ++j) data.points.col(j) = samples[j];

  NonrigidOptions options = Options();
  options.gate_fraction_of_height = 0.08;  // the bump starts 4% away
  const NonrigidResult r = DeformNonrigid(mesh, data, options);
  ASSERT_EQ(r.vertices.rows(), mesh.num_vertices());
  EXPECT_TRUE(r.warnings.empty());
  EXPECT_EQ(r.levels.size(), options.Schedule().size());

  double covered = 0, in_hole = 0, max_hole = 0;
  int num_covered = 0, num_hole = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d p = mesh.vertices.row(v);
    // Grid borders converge slower (one-sided data); the interior is judged.
    const bool border =
        p.x() < 0.05 * size || p.x() > 0.95 * size || p.y() < 0.05 * size || p.y() > 0.95 * size;
    if (border) continue;
    const double e = (r.vertices.row(v) - truth.row(v)).norm();
    if ((p.head<2>() - hole).norm() < hole_radius) {
      in_hole += e * e;
      max_hole = std::max(max_hole, e);
      ++num_hole;
    } else {
      covered += e * e;
      ++num_covered;
    }
  }
  const double rmse_covered = std::sqrt(covered / num_covered) / size;
  const double rmse_hole = std::sqrt(in_hole / num_hole) / size;
  // Data-covered region: within 0.5% of the size (the bump is 4%); what
  // remains is mostly sliding along the surface, which points cannot see.
  EXPECT_LT(rmse_covered, kCoveredRmse) << "covered rmse " << rmse_covered;
  // The hole interpolates smoothly: much better than the 4% bump, no spike.
  EXPECT_LT(rmse_hole, 0.01) << "hole rmse " << rmse_hole;
  EXPECT_LT(max_hole / size, 0.02);
  EXPECT_EQ(FlippedFaceFraction(mesh.vertices, r.vertices, mesh.faces), 0.0);
}

TEST_P(NonrigidTest, LandmarksAndRaysPullBoundPoints) {
  const double size = 100.0;
  const Mesh mesh = Grid(21, size);
  NonrigidData data;
  // One 3D landmark lifted by 3%; one ray (from above) through a point
  // shifted sideways by 2%.
  LandmarkTarget l;
  l.point.vertices.setConstant(10 * 21 + 10);
  l.target = mesh.vertices.row(10 * 21 + 10).transpose() + Eigen::Vector3d(0, 0, 3);
  data.landmarks.push_back(l);
  RayTarget ray;
  ray.point.vertices.setConstant(5 * 21 + 5);
  const Eigen::Vector3d goal = mesh.vertices.row(5 * 21 + 5).transpose() + Eigen::Vector3d(2, 0, 0);
  ray.origin = goal + Eigen::Vector3d(0, 0, 300);
  ray.direction = Eigen::Vector3d(0, 0, -1);
  data.rays.push_back(ray);
  NonrigidOptions options = Options();
  // The corners are held (without them a plane may tilt freely).
  for (int corner : {0, 20, 20 * 21, 20 * 21 + 20}) {
    LandmarkTarget anchor;
    anchor.point.vertices.setConstant(corner);
    anchor.target = mesh.vertices.row(corner).transpose();
    data.landmarks.push_back(anchor);
  }
  const NonrigidResult r = DeformNonrigid(mesh, data, options);
  const Eigen::Vector3d lm = r.vertices.row(10 * 21 + 10);
  EXPECT_NEAR(lm.z(), 3.0, 0.3);
  const Eigen::Vector3d rp = r.vertices.row(5 * 21 + 5);
  EXPECT_NEAR(rp.x(), goal.x(), 0.3);
  EXPECT_LT((r.vertices.row(20 * 21 + 20) - mesh.vertices.row(20 * 21 + 20)).norm(), 0.3);
  EXPECT_EQ(FlippedFaceFraction(mesh.vertices, r.vertices, mesh.faces), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Deformations, NonrigidTest,
                         ::testing::Values(std::string("affine"), std::string("displacement")),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

// Exact 3D landmarks on every other vertex of a grid, displaced by a known
// smooth field with tangential and normal parts (landmarks, unlike points,
// see sliding): the displacement variant recovers the field everywhere,
// including the vertices between the landmarks.
TEST(NonrigidDisplacementTest, RecoversAKnownSmoothDeformation) {
  const double size = 100.0;
  const int n = 21;
  const Mesh mesh = Grid(n, size);
  const auto field = [&](const Eigen::Vector3d& p) {
    const double u = p.x() / size, v = p.y() / size;
    return Eigen::Vector3d(
        0.02 * size * std::sin(2 * v), -0.015 * size * u * u,
        0.03 * size * std::exp(-6 * ((u - 0.4) * (u - 0.4) + (v - 0.6) * (v - 0.6))));
  };
  NonrigidData data;
  for (int i = 0; i < n; i += 2) {
    for (int j = 0; j < n; j += 2) {
      LandmarkTarget l;
      l.point.vertices.setConstant(i * n + j);
      const Eigen::Vector3d p = mesh.vertices.row(i * n + j);
      l.target = p + field(p);
      data.landmarks.push_back(l);
    }
  }
  NonrigidOptions options;
  options.deformation = "displacement";
  const NonrigidResult r = DeformNonrigid(mesh, data, options);
  ASSERT_EQ(r.vertices.rows(), mesh.num_vertices());
  EXPECT_TRUE(r.warnings.empty());
  double sum = 0, max_error = 0, sum_field = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d p = mesh.vertices.row(v);
    const double e = (r.vertices.row(v).transpose() - (p + field(p))).norm();
    sum += e * e;
    sum_field += field(p).squaredNorm();
    max_error = std::max(max_error, e);
  }
  const double rmse = std::sqrt(sum / mesh.num_vertices());
  const double rms_field = std::sqrt(sum_field / mesh.num_vertices());
  // The field is ~2-3% of the size; it is recovered to a small fraction.
  EXPECT_LT(rmse, 0.05 * rms_field) << "rmse " << rmse << " of a field of rms " << rms_field;
  EXPECT_LT(max_error / size, 0.003);
  EXPECT_EQ(FlippedFaceFraction(mesh.vertices, r.vertices, mesh.faces), 0.0);
}

TEST(NonrigidOptionsTest, RejectsBadOptions) {
  NonrigidOptions options;
  options.deformation = "affine";
  options.stiffness_schedule.clear();
  EXPECT_THROW(options.Check(), InputError);
  options = NonrigidOptions();
  options.trim_fraction = 0;
  EXPECT_THROW(options.Check(), InputError);
  options = NonrigidOptions();
  options.deformation = "rigid";
  EXPECT_THROW(options.Check(), InputError);
  options = NonrigidOptions();
  options.deformation = "displacement";
  options.stiffness_schedule.clear();  // the affine schedule is not used
  EXPECT_NO_THROW(options.Check());
  options.displacement_stiffness_schedule = {1.0, -1.0};
  EXPECT_THROW(options.Check(), InputError);
  options = NonrigidOptions();
  options.silhouette_weight = -1;
  EXPECT_THROW(options.Check(), InputError);
}

}  // namespace
}  // namespace headfit
