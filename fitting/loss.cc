#include "fitting/loss.h"

#include <Eigen/SVD>

namespace headfit {

Vertices FitPose::Apply(const Vertices& points) const {
  Vertices out = (scale * points * rotation.transpose()).rowwise() + translation.transpose();
  return out;
}

FitPose FitPose::After(const FitPose& first) const {
  FitPose s;
  s.rotation = rotation * first.rotation;
  s.scale = scale * first.scale;
  s.translation = scale * rotation * first.translation + translation;
  return s;
}

FitPose WeightedUmeyama(const Vertices& from, const Vertices& to, const Eigen::VectorXd& weights,
                        bool with_scale) {
  FitPose result;
  const double total = weights.sum();
  if (!(total > 0.0)) return result;
  const Eigen::RowVector3d mean_from = (weights.transpose() * from) / total;
  const Eigen::RowVector3d mean_to = (weights.transpose() * to) / total;
  const Vertices a = from.rowwise() - mean_from;
  const Vertices b = to.rowwise() - mean_to;
  // Cross-covariance sum_i w_i b_i a_i^T.
  const Eigen::Matrix3d cov = (b.transpose() * weights.asDiagonal() * a) / total;
  const double var_from =
      (a.array().square().rowwise().sum().matrix().transpose() * weights)(0) / total;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d d = Eigen::Vector3d::Ones();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) d[2] = -1.0;
  result.rotation = svd.matrixU() * d.asDiagonal() * svd.matrixV().transpose();
  if (with_scale && var_from > 0.0) {
    result.scale = svd.singularValues().dot(d) / var_from;
  }
  result.translation = mean_to.transpose() - result.scale * result.rotation * mean_from.transpose();
  return result;
}

double WeightedLoss(const Vertices& model_vertices, const Vertices& target,
                    const Eigen::VectorXd& omega, Eigen::VectorXd* norms) {
  const Eigen::VectorXd n = (model_vertices - target).rowwise().norm();
  if (norms != nullptr) *norms = n;
  return omega.dot(n);
}

Eigen::VectorXd LossGradient(const Vertices& model_vertices, const Vertices& target,
                             const Eigen::VectorXd& omega, const RowJacobian& jacobian) {
  const Vertices r = model_vertices - target;
  Eigen::VectorXd v(3 * r.rows());
  for (Eigen::Index i = 0; i < r.rows(); ++i) {
    const double n = r.row(i).norm();
    const double f = n > 0.0 ? omega[i] / n : 0.0;
    for (int c = 0; c < 3; ++c) v[3 * i + c] = f * r(i, c);
  }
  return jacobian.transpose() * v;
}

Eigen::VectorXd Flatten(const Vertices& vertices) {
  Eigen::VectorXd flat(3 * vertices.rows());
  for (Eigen::Index i = 0; i < vertices.rows(); ++i) {
    for (int c = 0; c < 3; ++c) flat[3 * i + c] = vertices(i, c);
  }
  return flat;
}

Vertices Unflatten(const Eigen::VectorXd& flat) {
  Vertices v(flat.size() / 3, 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    for (int c = 0; c < 3; ++c) v(i, c) = flat[3 * i + c];
  }
  return v;
}

}  // namespace headfit
