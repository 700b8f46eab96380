#include "core/mesh_query.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nanoflann.hpp>

namespace headfit {

// ---- PointIndex -------------------------------------------------------------

namespace {
struct Matrix3XAdaptor {
  const Eigen::Matrix3Xd* m;
  size_t kdtree_get_point_count() const { return m->cols(); }
  double kdtree_get_pt(uint32_t idx, size_t dim) const { return (*m)(dim, idx); }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Matrix3XAdaptor>,
                                        Matrix3XAdaptor, 3>;
}  // namespace

struct PointIndex::Impl {
  Matrix3XAdaptor adaptor;
  std::unique_ptr<KdTree> tree;
};

PointIndex::PointIndex(const Eigen::Matrix3Xd& points)
    : points_(points), impl_(std::make_unique<Impl>()) {
  impl_->adaptor.m = &points_;
  impl_->tree =
      std::make_unique<KdTree>(3, impl_->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
}

PointIndex::~PointIndex() = default;

void PointIndex::Nearest(const Eigen::Vector3d& query, int k, std::vector<int>* indices,
                         std::vector<double>* squared_distances) const {
  k = std::min(k, size());
  indices->clear();
  squared_distances->clear();
  if (k <= 0) return;
  std::vector<uint32_t> idx(k);
  std::vector<double> d2(k);
  const size_t found = impl_->tree->knnSearch(query.data(), k, idx.data(), d2.data());
  for (size_t i = 0; i < found; ++i) {
    indices->push_back(static_cast<int>(idx[i]));
    squared_distances->push_back(d2[i]);
  }
}

// ---- closest points on a mesh ----------------------------------------------

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                       Eigen::Vector3d* bary) {
  // Region classification (Ericson, Real-Time Collision Detection, 5.1.5).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    *bary = {1, 0, 0};
    return a;
  }
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) {
    *bary = {0, 1, 0};
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    *bary = {1 - v, v, 0};
    return a + v * ab;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) {
    *bary = {0, 0, 1};
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    *bary = {1 - w, 0, w};
    return a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    *bary = {0, 1 - w, w};
    return b + w * (c - b);
  }
  const double denom = va + vb + vc;
  if (!(std::abs(denom) > 0)) {  // degenerate triangle
    *bary = {1, 0, 0};
    return a;
  }
  const double v = vb / denom, w = vc / denom;
  *bary = {1 - v - w, v, w};
  return a + v * ab + w * ac;
}

SurfaceQuery::SurfaceQuery(const Vertices& vertices, const Faces& faces, int vertex_candidates)
    : vertices_(vertices),
      faces_(faces),
      vertex_faces_(vertices.rows()),
      vertex_points_(vertices.transpose()),
      vertex_candidates_(vertex_candidates) {
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) vertex_faces_[faces(f, k)].push_back(f);
  }
  index_ = std::make_unique<PointIndex>(vertex_points_);
}

SurfacePoint SurfaceQuery::Closest(const Eigen::Vector3d& query) const {
  std::vector<int> idx;
  std::vector<double> d2;
  index_->Nearest(query, vertex_candidates_, &idx, &d2);
  SurfacePoint best;
  best.distance = std::numeric_limits<double>::infinity();
  for (int v : idx) {
    for (int f : vertex_faces_[v]) {
      Eigen::Vector3d bary;
      const Eigen::Vector3d q = ClosestPointOnTriangle(
          query, vertices_.row(faces_(f, 0)).transpose(), vertices_.row(faces_(f, 1)).transpose(),
          vertices_.row(faces_(f, 2)).transpose(), &bary);
      const double d = (q - query).norm();
      if (d < best.distance) {
        best.distance = d;
        best.face = f;
        best.barycentric = bary;
        best.position = q;
      }
    }
  }
  return best;
}

// ---- ExactSurfaceDistance --------------------------------------------------

ExactSurfaceDistance::ExactSurfaceDistance(const Mesh& mesh) : mesh_(mesh) {
  lo_ = mesh.vertices.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi = mesh.vertices.colwise().maxCoeff().transpose();
  cell_ = std::max(2.0 * MeanEdgeLength(mesh), 1e-9);
  for (int k = 0; k < 3; ++k) {
    dims_[k] = std::max(1, static_cast<int>(std::ceil((hi[k] - lo_[k]) / cell_)) + 1);
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)).transpose(), b = a;
    for (int k = 1; k < 3; ++k) {
      a = a.cwiseMin(mesh.vertices.row(mesh.faces(f, k)).transpose());
      b = b.cwiseMax(mesh.vertices.row(mesh.faces(f, k)).transpose());
    }
    const Eigen::Vector3i c0 = CellOf(a), c1 = CellOf(b);
    for (int x = c0[0]; x <= c1[0]; ++x)
      for (int y = c0[1]; y <= c1[1]; ++y)
        for (int z = c0[2]; z <= c1[2]; ++z) cells_[Key(x, y, z)].push_back(f);
  }
}

double ExactSurfaceDistance::Distance(const Eigen::Vector3d& p) const {
  const Eigen::Vector3i c = CellOf(p);
  double best = std::numeric_limits<double>::infinity();
  const int max_ring = std::max({dims_[0], dims_[1], dims_[2]});
  for (int ring = 0; ring <= max_ring; ++ring) {
    // Every point within ring * cell of p lies in the searched cube.
    if (best <= (ring - 1) * cell_) break;
    for (int x = c[0] - ring; x <= c[0] + ring; ++x)
      for (int y = c[1] - ring; y <= c[1] + ring; ++y)
        for (int z = c[2] - ring; z <= c[2] + ring; ++z) {
          if (std::max({std::abs(x - c[0]), std::abs(y - c[1]), std::abs(z - c[2])}) != ring)
            continue;
          const auto it = cells_.find(Key(x, y, z));
          if (it == cells_.end()) continue;
          for (int f : it->second) {
            Eigen::Vector3d barycentric;
            const Eigen::Vector3d closest = ClosestPointOnTriangle(
                p, mesh_.vertices.row(mesh_.faces(f, 0)).transpose(),
                mesh_.vertices.row(mesh_.faces(f, 1)).transpose(),
                mesh_.vertices.row(mesh_.faces(f, 2)).transpose(), &barycentric);
            best = std::min(best, (p - closest).norm());
          }
        }
  }
  return best;
}

Eigen::Vector3i ExactSurfaceDistance::CellOf(const Eigen::Vector3d& p) const {
  Eigen::Vector3i c;
  for (int k = 0; k < 3; ++k) {
    c[k] = std::clamp(static_cast<int>(std::floor((p[k] - lo_[k]) / cell_)), 0, dims_[k] - 1);
  }
  return c;
}

int64_t ExactSurfaceDistance::Key(int x, int y, int z) const {
  return (static_cast<int64_t>(x) * dims_[1] + y) * dims_[2] + z;
}

}  // namespace headfit
