#include "calibration/rigid_alignment.h"

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>

#include "core/config.h"
#include "core/error.h"

namespace headfit {

Vertices Similarity::Apply(const Vertices& x) const {
  Vertices y = (scale * (x * rotation.transpose())).rowwise() + translation.transpose();
  return y;
}

Similarity Similarity::Inverse() const {
  Similarity inv;
  inv.scale = 1.0 / scale;
  inv.rotation = rotation.transpose();
  inv.translation = -inv.scale * (inv.rotation * translation);
  return inv;
}

Eigen::Matrix4d Similarity::Matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = scale * rotation;
  m.topRightCorner<3, 1>() = translation;
  return m;
}

nlohmann::json Similarity::ToJson() const {
  nlohmann::json rot = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rot.push_back({rotation(r, 0), rotation(r, 1), rotation(r, 2)});
  const Eigen::Matrix4d m = Matrix();
  nlohmann::json mat = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) mat.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return {{"scale", scale},
          {"rotation", rot},
          {"translation", {translation.x(), translation.y(), translation.z()}},
          {"matrix", mat}};
}

bool EstimateSimilarity(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                        const Eigen::VectorXd& weights, double fixed_scale, Similarity* result) {
  const int n = static_cast<int>(src.cols());
  if (n < 3 || dst.cols() != n) return false;
  Eigen::VectorXd w = weights.size() == n ? weights : Eigen::VectorXd::Ones(n);
  const double total = w.sum();
  if (!(total > 0)) return false;
  w /= total;
  const Eigen::Vector3d mu_src = src * w;
  const Eigen::Vector3d mu_dst = dst * w;
  const Eigen::Matrix3Xd a = src.colwise() - mu_src;
  const Eigen::Matrix3Xd b = dst.colwise() - mu_dst;
  const double var_src = (a.array().square().rowwise() * w.transpose().array()).sum();
  if (!(var_src > 0)) return false;
  const Eigen::Matrix3d cov = b * w.asDiagonal() * a.transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear (or coincident) points leave the rotation about their line free.
  if (sv(1) <= 1e-12 * std::max(sv(0), 1e-300)) return false;
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) s(2, 2) = -1;
  result->rotation = svd.matrixU() * s * svd.matrixV().transpose();
  result->scale = fixed_scale > 0 ? fixed_scale : (sv.asDiagonal() * s).trace() / var_src;
  result->translation = mu_dst - result->scale * result->rotation * mu_src;
  return std::isfinite(result->scale) && result->scale > 0;
}

const OptionSchema<RobustSimilarityOptions>& RobustSimilarityOptions::Schema() {
  using O = RobustSimilarityOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("calibrate")
          .Number("landmark_inlier_fraction", &O::inlier_fraction_of_extent, Range::Open(0, 1),
                  "The landmarks' RANSAC similarity counts a landmark as an inlier within this "
                  "fraction of the landmarks' extent.")
          .Number("ransac_iterations", &O::ransac_iterations, Range::AtLeast(1),
                  "RANSAC samples of that similarity.");
  return schema;
}

void RobustSimilarityOptions::Check() const {
  Schema().CheckValues(*this);
  CheckOption(irls_iterations >= 0, "RobustSimilarityOptions.irls_iterations", "must be >= 0");
}

RobustSimilarityResult EstimateSimilarityRobust(const Eigen::Matrix3Xd& src,
                                                const Eigen::Matrix3Xd& dst, double fixed_scale,
                                                const RobustSimilarityOptions& options) {
  const int n = static_cast<int>(src.cols());
  if (n < 3) {
    throw StageError("rigid alignment: only " + std::to_string(n) +
                     " landmark pairs (model landmark + triangulated landmark); need >= 3");
  }
  const Eigen::Vector3d centroid = dst.rowwise().mean();
  const double extent = std::sqrt((dst.colwise() - centroid).squaredNorm() / n);
  const double threshold = options.inlier_fraction_of_extent * extent;

  auto residuals = [&](const Similarity& t) {
    Eigen::VectorXd r(n);
    for (int i = 0; i < n; ++i) r[i] = (t.Apply(Eigen::Vector3d(src.col(i))) - dst.col(i)).norm();
    return r;
  };
  auto subset = [&](const std::vector<int>& idx, Eigen::Matrix3Xd* s, Eigen::Matrix3Xd* d) {
    s->resize(3, idx.size());
    d->resize(3, idx.size());
    for (size_t k = 0; k < idx.size(); ++k) {
      s->col(k) = src.col(idx[k]);
      d->col(k) = dst.col(idx[k]);
    }
  };

  // RANSAC: the hypothesis with most inliers (ties: smaller inlier error).
  std::mt19937 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  Similarity best;
  int best_count = -1;
  double best_cost = 0;
  Similarity all;
  if (EstimateSimilarity(src, dst, {}, fixed_scale, &all)) {
    // The all-pairs fit is a hypothesis too: with no outliers it is the best.
    const Eigen::VectorXd r = residuals(all);
    best = all;
    best_count = static_cast<int>((r.array() < threshold).count());
    best_cost = (r.array().min(threshold)).sum();
  }
  for (int it = 0; it < options.ransac_iterations && n > 3; ++it) {
    std::vector<int> idx = {pick(rng), pick(rng), pick(rng)};
    if (idx[0] == idx[1] || idx[0] == idx[2] || idx[1] == idx[2]) continue;
    Eigen::Matrix3Xd s, d;
    subset(idx, &s, &d);
    Similarity t;
    if (!EstimateSimilarity(s, d, {}, fixed_scale, &t)) continue;
    const Eigen::VectorXd r = residuals(t);
    const int count = static_cast<int>((r.array() < threshold).count());
    const double cost = (r.array().min(threshold)).sum();
    if (count > best_count || (count == best_count && cost < best_cost)) {
      best = t;
      best_count = count;
      best_cost = cost;
    }
  }
  if (best_count < 3) {
    throw StageError(
        "rigid alignment: the model landmarks and the triangulated landmarks do "
        "not agree on a similarity (fewer than 3 consistent pairs of " +
        std::to_string(n) + "); check landmarks.json / landmarks3d.json");
  }

  // IRLS with a Cauchy kernel, starting from the RANSAC inliers.
  RobustSimilarityResult result;
  result.transform = best;
  Eigen::VectorXd r = residuals(best);
  Eigen::VectorXd w = (r.array() < threshold).cast<double>();
  const double c = 0.5 * threshold;
  for (int it = 0; it < options.irls_iterations; ++it) {
    Similarity t;
    if (!EstimateSimilarity(src, dst, w, fixed_scale, &t)) break;
    result.transform = t;
    r = residuals(t);
    for (int i = 0; i < n; ++i) {
      w[i] = r[i] < 2 * threshold ? 1.0 / (1.0 + (r[i] / c) * (r[i] / c)) : 0.0;
    }
  }
  r = residuals(result.transform);
  result.inliers.resize(n);
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    result.inliers[i] = r[i] < threshold;
    if (result.inliers[i]) {
      ++result.num_inliers;
      sum += r[i] * r[i];
    }
  }
  result.rms_inliers = result.num_inliers > 0 ? std::sqrt(sum / result.num_inliers) : 0.0;
  return result;
}

// ---- trimmed ICP -------------------------------------------------------------

const OptionSchema<IcpOptions>& IcpOptions::Schema() {
  using O = IcpOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("calibrate")
          .Number("icp_iterations", &O::iterations, Range::AtLeast(0),
                  "Iterations of the rigid point-to-plane ICP that refines the landmarks' "
                  "similarity with the SfM points.")
          .Number("icp_gate_fraction", &O::gate_fraction_of_height, Range::Above(0),
                  "ICP ignores points further than this fraction of the head height from O.")
          .Number("icp_trim_fraction", &O::trim_fraction, Range::LeftOpen(0, 1),
                  "ICP keeps this fraction of the gated pairs with the smallest distances.")
          .Number("icp_landmark_weight", &O::landmark_weight, Range::AtLeast(0),
                  "Weight of the 3D landmarks in ICP against all points together: they hold "
                  "the face where the point cloud is ambiguous.");
  return schema;
}

void IcpOptions::Check() const { Schema().CheckValues(*this); }

namespace {

// One Gauss-Newton step of point-to-plane (points) + point-to-point
// (landmarks) for a similarity increment about `c`:
// x' = c + (1 + ds) R(w) (x - c) + dt, linearised in (w, dt, ds).
bool PointToPlaneStep(const std::vector<Eigen::Vector3d>& q, const std::vector<Eigen::Vector3d>& p,
                      const std::vector<Eigen::Vector3d>& n, const std::vector<double>& w,
                      const Eigen::Matrix3Xd& lq, const Eigen::Matrix3Xd& lp, double lw,
                      const Eigen::Vector3d& c, bool scale_free, Similarity* increment) {
  const int dof = scale_free ? 7 : 6;
  Eigen::Matrix<double, 7, 7> ata = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 1> atb = Eigen::Matrix<double, 7, 1>::Zero();
  auto add_row = [&](const Eigen::Matrix<double, 7, 1>& a, double b, double weight) {
    ata += weight * a * a.transpose();
    atb += weight * a * b;
  };
  for (size_t k = 0; k < q.size(); ++k) {
    const Eigen::Vector3d d = q[k] - c;
    Eigen::Matrix<double, 7, 1> a;
    a << d.cross(n[k]), n[k], n[k].dot(d);
    add_row(a, -n[k].dot(q[k] - p[k]), w[k]);
  }
  for (int k = 0; k < lq.cols(); ++k) {
    const Eigen::Vector3d d = lq.col(k) - c;
    for (int axis = 0; axis < 3; ++axis) {
      const Eigen::Vector3d e = Eigen::Vector3d::Unit(axis);
      Eigen::Matrix<double, 7, 1> a;
      a << d.cross(e), e, e.dot(d);
      add_row(a, -(lq(axis, k) - lp(axis, k)), lw);
    }
  }
  const Eigen::MatrixXd m = ata.topLeftCorner(dof, dof);
  Eigen::LDLT<Eigen::MatrixXd> ldlt(m);
  if (ldlt.info() != Eigen::Success) return false;
  const Eigen::VectorXd x = ldlt.solve(atb.head(dof));
  if (!x.allFinite()) return false;
  const Eigen::Vector3d omega = x.head<3>();
  const double ds = scale_free ? x[6] : 0.0;
  Similarity inc;
  inc.scale = 1.0 + ds;
  inc.rotation = omega.norm() > 0
                     ? Eigen::AngleAxisd(omega.norm(), omega.normalized()).toRotationMatrix()
                     : Eigen::Matrix3d::Identity();
  inc.translation = c + x.segment<3>(3) - inc.scale * inc.rotation * c;
  *increment = inc;
  return inc.scale > 0;
}

Similarity Compose(const Similarity& a, const Similarity& b) {  // a after b
  Similarity r;
  r.scale = a.scale * b.scale;
  r.rotation = a.rotation * b.rotation;
  r.translation = a.scale * (a.rotation * b.translation) + a.translation;
  // Re-orthonormalise against drift.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(r.rotation, Eigen::ComputeFullU | Eigen::ComputeFullV);
  r.rotation = svd.matrixU() * svd.matrixV().transpose();
  return r;
}

}  // namespace

IcpResult TrimmedIcp(const Mesh& mesh, const Eigen::Matrix3Xd& world_points,
                     const Eigen::Matrix3Xd& model_landmarks,
                     const Eigen::Matrix3Xd& world_landmarks, const Similarity& initial,
                     double fixed_scale, const IcpOptions& options) {
  IcpResult result;
  result.transform = initial;
  if (fixed_scale > 0) result.transform.scale = fixed_scale;
  const int n = static_cast<int>(world_points.cols());
  const int nl = static_cast<int>(model_landmarks.cols());
  const double model_height = BoundingBoxSize(mesh.vertices).maxCoeff();
  const Vertices model_normals = VertexNormals(mesh.vertices, mesh.faces);
  for (int it = 0; it < options.iterations && n > 0; ++it) {
    const Similarity& t = result.transform;
    const Vertices world_vertices = t.Apply(mesh.vertices);
    const SurfaceQuery query(world_vertices, mesh.faces);
    const double gate = options.gate_fraction_of_height * model_height * t.scale;
    std::vector<std::pair<double, int>> order;
    std::vector<SurfacePoint> closest(n);
    for (int j = 0; j < n; ++j) {
      closest[j] = query.Closest(world_points.col(j));
      if (closest[j].distance < gate) order.emplace_back(closest[j].distance, j);
    }
    if (order.size() < 7) break;
    std::sort(order.begin(), order.end());
    const size_t keep =
        std::max<size_t>(7, static_cast<size_t>(options.trim_fraction * order.size()));
    order.resize(std::min(keep, order.size()));
    const int np = static_cast<int>(order.size());
    double sum = 0;
    std::vector<Eigen::Vector3d> q(np), p(np), normals(np);
    std::vector<double> w(np, 1.0);
    const double robust = 0.5 * gate;
    for (int k = 0; k < np; ++k) {
      const SurfacePoint& s = closest[order[k].second];
      Eigen::Vector3d nm = Eigen::Vector3d::Zero();
      for (int c = 0; c < 3; ++c) {
        nm += s.barycentric[c] * model_normals.row(mesh.faces(s.face, c)).transpose();
      }
      q[k] = s.position;
      p[k] = world_points.col(order[k].second);
      normals[k] = (t.rotation * nm).normalized();
      const double r = order[k].first / robust;
      w[k] = 1.0 / (1.0 + r * r);  // Cauchy IRLS weight
      sum += order[k].first * order[k].first;
    }
    Eigen::Matrix3Xd lq(3, nl);
    for (int k = 0; k < nl; ++k) lq.col(k) = t.Apply(Eigen::Vector3d(model_landmarks.col(k)));
    double wsum = 0;
    for (double x : w) wsum += x;
    const double landmark_each = nl > 0 ? options.landmark_weight * wsum / nl : 0.0;
    result.num_pairs = np;
    result.rms_points = std::sqrt(sum / np);
    result.rms_history.push_back(result.rms_points);
    Eigen::Vector3d center = Eigen::Vector3d::Zero();
    for (const auto& x : q) center += x;
    center /= np;
    Similarity increment;
    if (!PointToPlaneStep(q, p, normals, w, lq, world_landmarks, landmark_each, center,
                          fixed_scale <= 0, &increment)) {
      break;
    }
    const Similarity next = Compose(increment, t);
    // Change measured as the largest displacement of the model's vertices.
    const double change = (next.Apply(mesh.vertices) - world_vertices).rowwise().norm().maxCoeff();
    result.transform = next;
    if (fixed_scale > 0) result.transform.scale = fixed_scale;
    result.iterations = it + 1;
    if (change < options.convergence_fraction * model_height * t.scale) break;
  }
  double lsum = 0;
  for (int k = 0; k < nl; ++k) {
    lsum +=
        (result.transform.Apply(Eigen::Vector3d(model_landmarks.col(k))) - world_landmarks.col(k))
            .squaredNorm();
  }
  result.rms_landmarks = nl > 0 ? std::sqrt(lsum / nl) : 0.0;
  return result;
}

}  // namespace headfit
