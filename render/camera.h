// Pinhole cameras in the OpenCV convention: camera x right, y down, z
// forward; pixel coordinates are 0-based with pixel centres at integers, so
// pixel (i, j) covers [i - 0.5, i + 0.5] x [j - 0.5, j + 0.5].
#ifndef HEADFIT_RENDER_CAMERA_H_
#define HEADFIT_RENDER_CAMERA_H_

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>

namespace headfit {

struct PinholeCamera {
  int width = 0;
  int height = 0;
  double fx = 1.0;
  double fy = 1.0;
  double cx = 0.0;
  double cy = 0.0;
  Eigen::Matrix4d camera_from_world = Eigen::Matrix4d::Identity();

  Eigen::Vector3d ToCamera(const Eigen::Vector3d& world) const {
    return camera_from_world.topLeftCorner<3, 3>() * world +
           camera_from_world.topRightCorner<3, 1>();
  }
  // Pixel of a camera-space point with z > 0.
  Eigen::Vector2d ProjectCamera(const Eigen::Vector3d& p) const {
    return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
  }
  // Camera centre in world coordinates.
  Eigen::Vector3d Center() const;
  // The same view sampled `factor` times more densely in each direction:
  // sub-pixel (s*i + a, s*j + b) of the result lies at pixel
  // (i + (a + 0.5)/s - 0.5, j + (b + 0.5)/s - 0.5) of this camera.
  PinholeCamera Supersampled(int factor) const;

  // {"width","height","fx","fy","cx","cy","camera_from_world": 4 rows}.
  nlohmann::json ToJson() const;
  // Reads the fields above (width/height optional when given separately);
  // throws InputError naming `source`.
  static PinholeCamera FromJson(const nlohmann::json& json, const std::string& source);
};

// camera_from_world of a camera at `eye` looking at `target`, with `up`
// appearing upwards in the image (up must not be parallel to the view).
Eigen::Matrix4d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                       const Eigen::Vector3d& up);

// A 4x4 matrix as a list of 4 rows, and back (InputError naming `source`).
// MatrixFromJson reads a rigid camera_from_world.
nlohmann::json MatrixToJson(const Eigen::Matrix4d& matrix);
Eigen::Matrix4d MatrixFromJson(const nlohmann::json& json, const std::string& source);
// A similarity transform (e.g. world_from_model of alignment.json) as 4
// rows: the upper 3x3 is s*R with s > 0 and R a rotation, the last row
// 0 0 0 1. Throws InputError naming `source` and `key` otherwise.
Eigen::Matrix4d SimilarityFromJson(const nlohmann::json& json, const std::string& source,
                                   const std::string& key);
// A similarity as headfit writes one (Similarity::ToJson in alignment.json,
// fit/pose.json): an object with "scale" (> 0), "rotation" (3 rows of 3) and
// "translation" (3 numbers), or with a 4x4 "matrix", which is then used.
// Checked as SimilarityFromJson; InputError naming `source` and `key` (the
// object's key, for the message) otherwise.
Eigen::Matrix4d SimilarityFromObject(const nlohmann::json& json, const std::string& source,
                                     const std::string& key);

}  // namespace headfit

#endif  // HEADFIT_RENDER_CAMERA_H_
