#include "core/mesh_query.h"

#include <gtest/gtest.h>

#include <random>

namespace headfit {
namespace {

constexpr double kTight = 1e-9;

Eigen::Matrix3Xd RandomPoints(int n, double extent, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-extent, extent);
  Eigen::Matrix3Xd p(3, n);
  for (int j = 0; j < n; ++j) p.col(j) = Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  return p;
}

// A closed, even mesh: an octahedron's faces subdivided and pushed onto a
// unit sphere.
Mesh Sphere() {
  Mesh mesh;
  std::vector<Eigen::Vector3d> v = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},
                                    {0, -1, 0}, {0, 0, 1},  {0, 0, -1}};
  std::vector<Eigen::Vector3i> f = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                                    {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int level = 0; level < 3; ++level) {
    std::vector<Eigen::Vector3i> next;
    for (const auto& t : f) {
      int m[3];
      for (int e = 0; e < 3; ++e) {
        v.push_back((v[t[e]] + v[t[(e + 1) % 3]]).normalized());
        m[e] = static_cast<int>(v.size()) - 1;
      }
      next.push_back({t[0], m[0], m[2]});
      next.push_back({m[0], t[1], m[1]});
      next.push_back({m[2], m[1], t[2]});
      next.push_back({m[0], m[1], m[2]});
    }
    f = next;
  }
  mesh.vertices.resize(v.size(), 3);
  for (size_t i = 0; i < v.size(); ++i) mesh.vertices.row(i) = v[i];
  mesh.faces.resize(f.size(), 3);
  for (size_t i = 0; i < f.size(); ++i) mesh.faces.row(i) = f[i];
  return mesh;
}

double BruteForceDistance(const Mesh& mesh, const Eigen::Vector3d& p) {
  double best = 1e300;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    Eigen::Vector3d bary;
    const Eigen::Vector3d q =
        ClosestPointOnTriangle(p, mesh.vertices.row(mesh.faces(f, 0)).transpose(),
                               mesh.vertices.row(mesh.faces(f, 1)).transpose(),
                               mesh.vertices.row(mesh.faces(f, 2)).transpose(), &bary);
    best = std::min(best, (q - p).norm());
  }
  return best;
}

TEST(PointIndexTest, MatchesBruteForce) {
  std::mt19937 rng(3);
  const Eigen::Matrix3Xd points = RandomPoints(500, 1.0, &rng);
  const PointIndex index(points);
  const Eigen::Matrix3Xd queries = RandomPoints(50, 1.2, &rng);
  std::vector<int> idx;
  std::vector<double> d2;
  for (int q = 0; q < queries.cols(); ++q) {
    index.Nearest(queries.col(q), 3, &idx, &d2);
    ASSERT_EQ(idx.size(), 3u);
    Eigen::Index best;
    const double brute =
        (points.colwise() - queries.col(q)).colwise().squaredNorm().minCoeff(&best);
    EXPECT_EQ(idx[0], best);
    EXPECT_NEAR(d2[0], brute, kTight);
    EXPECT_LE(d2[0], d2[1]);
  }
}

TEST(ClosestPointOnTriangleTest, MatchesDenseSampling) {
  std::mt19937 rng(4);
  const Eigen::Vector3d a(0, 0, 0), b(1, 0.1, 0), c(0.2, 1, 0.3);
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::Vector3d p = RandomPoints(1, 1.5, &rng).col(0);
    Eigen::Vector3d bary;
    const Eigen::Vector3d q = ClosestPointOnTriangle(p, a, b, c, &bary);
    EXPECT_NEAR(bary.sum(), 1.0, kTight);
    EXPECT_GE(bary.minCoeff(), -kTight);
    EXPECT_LT((bary[0] * a + bary[1] * b + bary[2] * c - q).norm(), kTight);
    double best = 1e300;
    const int steps = 200;
    for (int i = 0; i <= steps; ++i) {
      for (int j = 0; i + j <= steps; ++j) {
        const double u = double(i) / steps, v = double(j) / steps;
        best = std::min(best, (a + u * (b - a) + v * (c - a) - p).norm());
      }
    }
    // The sampled minimum can only be larger, by at most the sample spacing.
    EXPECT_LE((q - p).norm(), best + kTight);
    EXPECT_GE((q - p).norm(), best - 0.01);
  }
}

// Both mesh queries find the nearest face: SurfaceQuery for points near the
// surface (its contract), ExactSurfaceDistance for any point.
TEST(MeshQueryTest, SurfaceQueriesMatchBruteForce) {
  const Mesh sphere = Sphere();
  const SurfaceQuery near_query(sphere.vertices, sphere.faces);
  const ExactSurfaceDistance exact(sphere);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> radius(0.95, 1.05);
  const Eigen::Matrix3Xd directions = RandomPoints(40, 1.0, &rng);
  for (const Eigen::Vector3d& direction : directions.colwise()) {
    const Eigen::Vector3d p = radius(rng) * direction.normalized();
    const double brute = BruteForceDistance(sphere, p);
    const SurfacePoint closest = near_query.Closest(p);
    EXPECT_NEAR(closest.distance, brute, kTight);
    EXPECT_NEAR((closest.position - p).norm(), closest.distance, kTight);
    EXPECT_NEAR(exact.Distance(p), brute, kTight);
  }
  // Far from the surface (the evaluation of a poor fit): still exact.
  const Eigen::Matrix3Xd far_points = RandomPoints(20, 4.0, &rng);
  for (const Eigen::Vector3d& p : far_points.colwise()) {
    EXPECT_NEAR(exact.Distance(p), BruteForceDistance(sphere, p), kTight);
  }
}

}  // namespace
}  // namespace headfit
