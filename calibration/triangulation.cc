#include "calibration/triangulation.h"

#include <ceres/ceres.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/config.h"

namespace headfit {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Reprojection residual of one observation, weighted; distortion included so
// that the error is measured in the photo's pixels.
struct ReprojectionCost {
  ReprojectionCost(const TriangulationView& view, const Eigen::Vector2d& pixel, double weight)
      : view_(view), pixel_(pixel), weight_(weight) {}

  template <typename T>
  bool operator()(const T* const point, T* residual) const {
    const Eigen::Matrix4d& m = view_.camera_from_world;
    T camera[3];
    for (int r = 0; r < 3; ++r) {
      camera[r] =
          T(m(r, 0)) * point[0] + T(m(r, 1)) * point[1] + T(m(r, 2)) * point[2] + T(m(r, 3));
    }
    const CameraIntrinsics& k = view_.intrinsics;
    const T x = camera[0] / camera[2];
    const T y = camera[1] / camera[2];
    const T r2 = x * x + y * y;
    const T radial = T(1.0) + T(k.k1) * r2 + T(k.k2) * r2 * r2;
    const T dx = x * radial + T(2.0 * k.p1) * x * y + T(k.p2) * (r2 + T(2.0) * x * x);
    const T dy = y * radial + T(k.p1) * (r2 + T(2.0) * y * y) + T(2.0 * k.p2) * x * y;
    residual[0] = T(weight_) * (T(k.fx) * dx + T(k.cx) - T(pixel_.x()));
    residual[1] = T(weight_) * (T(k.fy) * dy + T(k.cy) - T(pixel_.y()));
    return true;
  }

  TriangulationView view_;
  Eigen::Vector2d pixel_;
  double weight_;
};

Eigen::Vector3d Centre(const TriangulationView& view) {
  const Eigen::Matrix3d r = view.camera_from_world.topLeftCorner<3, 3>();
  return -r.transpose() * view.camera_from_world.topRightCorner<3, 1>();
}

double Depth(const TriangulationView& view, const Eigen::Vector3d& point) {
  return view.camera_from_world.row(2).head<3>().dot(point) + view.camera_from_world(2, 3);
}

std::vector<PointObservation> Subset(const std::vector<PointObservation>& all,
                                     const std::vector<int>& indices) {
  std::vector<PointObservation> subset;
  for (int i : indices) subset.push_back(all[i]);
  return subset;
}

void Refine(const std::vector<TriangulationView>& views,
            const std::vector<PointObservation>& observations, double loss_scale,
            Eigen::Vector3d* point) {
  ceres::Problem problem;
  double xyz[3] = {point->x(), point->y(), point->z()};
  for (const auto& o : observations) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 3>(
            new ReprojectionCost(views[o.view], o.pixel, std::sqrt(std::max(o.weight, 1e-6)))),
        new ceres::CauchyLoss(loss_scale), xyz);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  const Eigen::Vector3d refined(xyz[0], xyz[1], xyz[2]);
  if (refined.allFinite()) *point = refined;
}

}  // namespace

const OptionSchema<TriangulationOptions>& TriangulationOptions::Schema() {
  using O = TriangulationOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("reconstruct")
          .Number("landmark_max_reprojection_error_px", &O::max_reprojection_error_px,
                  Range::Above(0),
                  "Landmark triangulation: observations reprojecting further than this are "
                  "outliers.")
          .Number("landmark_robust_loss_px", &O::robust_loss_scale_px, Range::Above(0),
                  "Scale of the Cauchy loss of the landmarks' refinement, pixels.")
          .Number("landmark_min_confidence", &O::min_confidence, Range::Closed(0, 1),
                  "Landmarks less confident than this are not triangulated (a face box "
                  "guessed from the neighbouring views gives 0.25).")
          .Number("landmark_min_views", &O::min_views, Range::AtLeast(2),
                  "Inlier views a landmark needs.")
          .Number("landmark_min_angle_deg", &O::min_triangulation_angle_deg,
                  Range::RightOpen(0, 90),
                  "The widest angle between a landmark's inlier rays must reach this: smaller "
                  "baselines give depth that is mostly noise.");
  return schema;
}

void TriangulationOptions::Check() const { Schema().CheckValues(*this); }

double ReprojectionError(const TriangulationView& view, const Eigen::Vector3d& point,
                         const Eigen::Vector2d& pixel) {
  const Eigen::Vector3d camera = view.camera_from_world.topLeftCorner<3, 3>() * point +
                                 view.camera_from_world.topRightCorner<3, 1>();
  if (!(camera.z() > 0)) return std::numeric_limits<double>::infinity();
  return (view.intrinsics.Project(camera) - pixel).norm();
}

std::optional<Eigen::Vector3d> TriangulateDlt(const std::vector<TriangulationView>& views,
                                              const std::vector<PointObservation>& observations) {
  if (observations.size() < 2) return std::nullopt;
  Eigen::MatrixXd a(2 * observations.size(), 4);
  for (size_t i = 0; i < observations.size(); ++i) {
    const auto& o = observations[i];
    const TriangulationView& view = views[o.view];
    // Normalised, undistorted coordinates keep the system well conditioned.
    const Eigen::Vector2d n = view.intrinsics.Unproject(o.pixel);
    const Eigen::Matrix<double, 3, 4> p = view.camera_from_world.topRows<3>();
    const double w = std::sqrt(std::max(o.weight, 1e-6));
    a.row(2 * i) = w * (n.x() * p.row(2) - p.row(0));
    a.row(2 * i + 1) = w * (n.y() * p.row(2) - p.row(1));
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::Vector4d x = svd.matrixV().col(3);
  if (std::abs(x.w()) < 1e-12 * x.head<3>().norm()) return std::nullopt;  // at infinity
  const Eigen::Vector3d point = x.head<3>() / x.w();
  if (!point.allFinite()) return std::nullopt;
  return point;
}

TriangulatedPoint TriangulateRobust(const std::vector<TriangulationView>& views,
                                    const std::vector<PointObservation>& all_observations,
                                    const TriangulationOptions& options) {
  TriangulatedPoint result;
  std::vector<PointObservation> observations;
  for (const auto& o : all_observations) {
    if (o.weight >= options.min_confidence) {
      observations.push_back(o);
    } else {
      result.outlier_views.push_back(o.view);
    }
  }
  const int n = static_cast<int>(observations.size());
  if (n < options.min_views) {
    result.failure =
        "seen in " + std::to_string(n) + " view(s), need " + std::to_string(options.min_views);
    for (const auto& o : observations) result.outlier_views.push_back(o.view);
    return result;
  }
  auto inliers_of = [&](const Eigen::Vector3d& point, double* error_sum) {
    std::vector<int> inliers;
    *error_sum = 0;
    for (int i = 0; i < n; ++i) {
      const double e = ReprojectionError(views[observations[i].view], point, observations[i].pixel);
      if (e <= options.max_reprojection_error_px) {
        inliers.push_back(i);
        *error_sum += e;
      }
    }
    return inliers;
  };

  // Consensus: every pair hypothesises a point; keep the one most views agree
  // with (then the smallest error). Views are few (tens), so pairs are cheap.
  std::vector<int> best;
  double best_error = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const auto point = TriangulateDlt(views, {observations[i], observations[j]});
      if (!point) continue;
      if (Depth(views[observations[i].view], *point) <= 0 ||
          Depth(views[observations[j].view], *point) <= 0) {
        continue;
      }
      double error = 0;
      auto inliers = inliers_of(*point, &error);
      if (inliers.size() > best.size() || (inliers.size() == best.size() && error < best_error)) {
        best = std::move(inliers);
        best_error = error;
      }
    }
  }
  if (static_cast<int>(best.size()) < options.min_views) {
    result.failure = "no " + std::to_string(options.min_views) +
                     " views agree within the reprojection threshold";
    for (const auto& o : observations) result.outlier_views.push_back(o.view);
    return result;
  }

  auto point = TriangulateDlt(views, Subset(observations, best));
  if (!point) {
    result.failure = "degenerate geometry";
    return result;
  }
  // Refine on the consensus set, re-select inliers, refine once more.
  Refine(views, Subset(observations, best), options.robust_loss_scale_px, &*point);
  double error = 0;
  std::vector<int> inliers = inliers_of(*point, &error);
  if (static_cast<int>(inliers.size()) < options.min_views) {
    result.failure = "too few inliers after refinement";
    return result;
  }
  if (inliers != best)
    Refine(views, Subset(observations, inliers), options.robust_loss_scale_px, &*point);
  inliers = inliers_of(*point, &error);
  if (static_cast<int>(inliers.size()) < options.min_views) {
    result.failure = "too few inliers after refinement";
    return result;
  }

  double max_angle = 0;
  double squared = 0;
  for (size_t a = 0; a < inliers.size(); ++a) {
    const auto& o = observations[inliers[a]];
    const double e = ReprojectionError(views[o.view], *point, o.pixel);
    squared += e * e;
    const Eigen::Vector3d ray_a = (*point - Centre(views[o.view])).normalized();
    for (size_t b = a + 1; b < inliers.size(); ++b) {
      const Eigen::Vector3d ray_b =
          (*point - Centre(views[observations[inliers[b]].view])).normalized();
      max_angle = std::max(max_angle, std::acos(std::clamp(ray_a.dot(ray_b), -1.0, 1.0)));
    }
  }
  std::vector<bool> is_inlier(n, false);
  for (int i : inliers) is_inlier[i] = true;
  for (int i = 0; i < n; ++i) {
    (is_inlier[i] ? result.inlier_views : result.outlier_views).push_back(observations[i].view);
  }
  result.rms_reprojection_error_px = std::sqrt(squared / inliers.size());
  if (max_angle * 180 / kPi < options.min_triangulation_angle_deg) {
    result.failure = "triangulation angle " + std::to_string(max_angle * 180 / kPi) +
                     " deg is below the minimum";
    return result;
  }
  result.xyz = *point;
  return result;
}

}  // namespace headfit
