// Queries on a triangle mesh and a point set: one closest-point-on-triangle
// routine, a k-d tree over points, and two closest-point-on-mesh queries
// with different guarantees:
//  - SurfaceQuery: candidates are the faces around the k nearest vertices;
//    exact for points near a reasonably even mesh (calibrate's data points
//    within its gates), and fast enough for every ICP round.
//  - ExactSurfaceDistance: a uniform grid of the faces searched ring by ring
//    until no nearer face can exist; exact for any point, for the
//    evaluation against a truth mesh.
#ifndef HEADFIT_CORE_MESH_QUERY_H_
#define HEADFIT_CORE_MESH_QUERY_H_

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>

#include "core/mesh.h"

namespace headfit {

// Exact nearest neighbours in a fixed 3D point set (k-d tree).
class PointIndex {
 public:
  explicit PointIndex(const Eigen::Matrix3Xd& points);
  ~PointIndex();
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;

  int size() const { return static_cast<int>(points_.cols()); }
  const Eigen::Matrix3Xd& points() const { return points_; }
  // Up to k nearest points (indices, squared distances), nearest first.
  void Nearest(const Eigen::Vector3d& query, int k, std::vector<int>* indices,
               std::vector<double>* squared_distances) const;

 private:
  struct Impl;
  Eigen::Matrix3Xd points_;
  std::unique_ptr<Impl> impl_;
};

// A point on a triangle mesh: face and barycentric weights.
struct SurfacePoint {
  int face = -1;
  Eigen::Vector3d barycentric = Eigen::Vector3d(1, 0, 0);
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double distance = 0.0;
};

// Closest points on a mesh: candidates are the faces around the k nearest
// vertices, which is exact for queries near a reasonably even mesh (the case
// here: data points within the ICP gate of the surface).
class SurfaceQuery {
 public:
  SurfaceQuery(const Vertices& vertices, const Faces& faces, int vertex_candidates = 6);
  SurfacePoint Closest(const Eigen::Vector3d& query) const;

 private:
  Vertices vertices_;
  Faces faces_;
  std::vector<std::vector<int>> vertex_faces_;
  Eigen::Matrix3Xd vertex_points_;
  std::unique_ptr<PointIndex> index_;
  int vertex_candidates_;
};

// Closest point on triangle (a, b, c) to p; barycentric weights out.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* barycentric);

class ExactSurfaceDistance {
 public:
  // `mesh` must outlive the query.
  explicit ExactSurfaceDistance(const Mesh& mesh);
  double Distance(const Eigen::Vector3d& p) const;

 private:
  Eigen::Vector3i CellOf(const Eigen::Vector3d& p) const;
  int64_t Key(int x, int y, int z) const;

  const Mesh& mesh_;
  Eigen::Vector3d lo_;
  double cell_;
  int dims_[3];
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

}  // namespace headfit

#endif  // HEADFIT_CORE_MESH_QUERY_H_
