#include "calibration/view.h"

#include <Eigen/Geometry>

namespace headfit {

namespace {

Eigen::Vector2d Distort(const CalibrationView& v, const Eigen::Vector2d& n) {
  const double x = n.x(), y = n.y(), r2 = x * x + y * y;
  const double radial = 1 + v.k1 * r2 + v.k2 * r2 * r2;
  return {x * radial + 2 * v.p1 * x * y + v.p2 * (r2 + 2 * x * x),
          y * radial + v.p1 * (r2 + 2 * y * y) + 2 * v.p2 * x * y};
}

}  // namespace

Eigen::Vector2d CalibrationView::Project(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d p = ToCamera(world);
  const Eigen::Vector2d d = Distort(*this, {p.x() / p.z(), p.y() / p.z()});
  return {fx * d.x() + cx, fy * d.y() + cy};
}

Eigen::Vector3d CalibrationView::Center() const {
  const Eigen::Matrix3d r = camera_from_world.topLeftCorner<3, 3>();
  return -r.transpose() * camera_from_world.topRightCorner<3, 1>();
}

Eigen::Vector3d CalibrationView::RayDirection(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  Eigen::Vector2d n = distorted;
  // Undistort by fixed-point iteration (converges for moderate distortion).
  for (int it = 0; it < 20 && (k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0); ++it) {
    n += distorted - Distort(*this, n);
  }
  const Eigen::Matrix3d r = camera_from_world.topLeftCorner<3, 3>();
  return (r.transpose() * Eigen::Vector3d(n.x(), n.y(), 1.0)).normalized();
}

}  // namespace headfit
