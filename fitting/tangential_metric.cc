#include "fitting/tangential_metric.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "fitting/region_weights.h"

namespace headfit {

Vertices TangentialMetric::Apply(const Vertices& vertices) const {
  if (IsIdentity()) return vertices;
  Vertices out(vertices.rows(), 3);
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    out.row(i) = (roots[i] * vertices.row(i).transpose()).transpose();
  }
  return out;
}

Eigen::SparseMatrix<double> TangentialMetric::Apply(
    const Eigen::SparseMatrix<double>& jacobian) const {
  if (IsIdentity()) return jacobian;
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(roots.size() * 9);
  for (size_t i = 0; i < roots.size(); ++i) {
    const int row = static_cast<int>(3 * i);
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b) {
        if (roots[i](a, b) != 0.0) entries.emplace_back(row + a, row + b, roots[i](a, b));
      }
    }
  }
  Eigen::SparseMatrix<double> block(jacobian.rows(), jacobian.rows());
  block.setFromTriplets(entries.begin(), entries.end());
  Eigen::SparseMatrix<double> out = block * jacobian;
  out.makeCompressed();
  return out;
}

Eigen::MatrixXd TangentialMetric::Apply(const Eigen::MatrixXd& jacobian) const {
  if (IsIdentity()) return jacobian;
  Eigen::MatrixXd out(jacobian.rows(), jacobian.cols());
  for (size_t i = 0; i < roots.size(); ++i) {
    out.middleRows<3>(static_cast<Eigen::Index>(3 * i)) =
        roots[i] * jacobian.middleRows<3>(static_cast<Eigen::Index>(3 * i));
  }
  return out;
}

TangentialMetric MakeTangentialMetric(const HeadModel& model, const Vertices& base_vertices,
                                      double tangential_weight, double radius) {
  TangentialMetric metric;
  const Eigen::Index n = base_vertices.rows();
  if (tangential_weight >= 1.0 || n == 0) return metric;

  const Faces& faces = model.GetFaces();
  std::vector<Eigen::Vector3d> landmarks;
  for (const auto& [ibug, position] : LandmarkPositions(model, base_vertices)) {
    landmarks.push_back(position);
  }
  const double head_height = HeadHeight(model, base_vertices);
  if (landmarks.empty() || !(head_height > 0.0) || !(radius > 0.0)) return metric;

  // Seam copies share one normal: split normals would weigh the same point's
  // residual differently on the two sides of a UV seam.
  const Vertices split_normals = VertexNormals(base_vertices, faces);
  const std::vector<int> weld = model.WeldMap();
  Vertices normals = Vertices::Zero(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) normals.row(weld[i]) += split_normals.row(i);
  for (Eigen::Index i = 0; i < n; ++i) normals.row(i) = normals.row(weld[i]);

  const double length = radius * head_height;
  metric.roots.resize(static_cast<size_t>(n));
  metric.tangential_weight.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = base_vertices.row(i).transpose();
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& l : landmarks) nearest = std::min(nearest, (p - l).squaredNorm());
    const double w = std::max(tangential_weight, std::exp(-nearest / (length * length)));
    metric.tangential_weight[i] = w;
    const Eigen::Vector3d normal = normals.row(i).transpose();
    const double norm = normal.norm();
    if (!(norm > 0.0)) {
      // No face around the vertex: no surface to be tangential to.
      metric.roots[static_cast<size_t>(i)].setIdentity();
      metric.tangential_weight[i] = 1.0;
      continue;
    }
    const Eigen::Vector3d unit = normal / norm;
    const Eigen::Matrix3d across = unit * unit.transpose();
    metric.roots[static_cast<size_t>(i)] =
        across + std::sqrt(w) * (Eigen::Matrix3d::Identity() - across);
  }
  return metric;
}

}  // namespace headfit
