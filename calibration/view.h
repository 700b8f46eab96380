// A registered photo as the calibrate stage sees it: pinhole intrinsics with
// radial-tangential distortion, pose, 2D landmarks and the head's silhouette.
#ifndef HEADFIT_CALIBRATION_VIEW_H_
#define HEADFIT_CALIBRATION_VIEW_H_

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace headfit {

// One registered photo: pinhole intrinsics, pose and its 2D landmarks.
struct CalibrationView {
  std::string name;
  bool registered = false;
  int width = 0;  // 0 when unknown
  int height = 0;
  double fx = 1, fy = 1, cx = 0, cy = 0;
  // Radial-tangential distortion (OpenCV/COLMAP convention), 0 = none.
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0;
  Eigen::Matrix4d camera_from_world = Eigen::Matrix4d::Identity();
  // 68 entries (iBUG order): pixel x, y (0-based) and confidence; nullopt
  // where the detector found no point.
  std::vector<std::optional<Eigen::Vector3d>> landmarks;
  // The head's outline: width x height pixels, row-major, nonzero = head;
  // empty when the landmarks stage wrote no silhouette for this photo.
  std::vector<uint8_t> silhouette;

  bool HasSilhouette() const {
    return width > 0 && height > 0 && silhouette.size() == static_cast<size_t>(width) * height;
  }
  // Whether the pixel nearest to `pixel` is head (false outside the image).
  bool InSilhouette(const Eigen::Vector2d& pixel) const {
    const long x = std::lround(pixel.x()), y = std::lround(pixel.y());
    if (x < 0 || y < 0 || x >= width || y >= height) return false;
    return silhouette[static_cast<size_t>(y) * width + x] != 0;
  }

  Eigen::Vector3d ToCamera(const Eigen::Vector3d& world) const {
    return camera_from_world.topLeftCorner<3, 3>() * world +
           camera_from_world.topRightCorner<3, 1>();
  }
  // Pixel of a world point (in front of the camera), with distortion.
  Eigen::Vector2d Project(const Eigen::Vector3d& world) const;
  Eigen::Vector3d Center() const;
  // Unit viewing ray of a pixel, in world coordinates.
  Eigen::Vector3d RayDirection(const Eigen::Vector2d& pixel) const;
};

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_VIEW_H_
