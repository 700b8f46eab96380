// COLMAP's sparse text model (cameras.txt, images.txt, points3D.txt): the one
// place that parses and writes it, and the camera models headfit projects
// with. COLMAP stores each image's pose as cam_from_world: a unit quaternion
// (qw, qx, qy, qz) and a translation, x_cam = R * x_world + t.
#ifndef HEADFIT_CALIBRATION_COLMAP_MODEL_H_
#define HEADFIT_CALIBRATION_COLMAP_MODEL_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace headfit {

// A pinhole camera with OpenCV-style distortion (k1, k2, p1, p2), which covers
// COLMAP's SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL and OPENCV models.
struct CameraIntrinsics {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0;

  // Pixel of a point in camera coordinates (z > 0 expected).
  Eigen::Vector2d Project(const Eigen::Vector3d& point_camera) const;
  // Distorts normalised coordinates (x/z, y/z).
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalised) const;
  // Normalised undistorted coordinates of a pixel (fixed-point iteration).
  Eigen::Vector2d Unproject(const Eigen::Vector2d& pixel) const;
  bool HasDistortion() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0; }
};

struct ColmapCamera {
  int camera_id = 0;
  std::string model;  // "PINHOLE", "SIMPLE_RADIAL", ...
  int width = 0;
  int height = 0;
  std::vector<double> params;

  // The parameters as they are (COLMAP pixel convention); throws InputError
  // for models headfit does not support (fisheye etc.).
  CameraIntrinsics RawIntrinsics() const;
};

struct ColmapObservation {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  int64_t point3d_id = -1;  // -1: not triangulated
};

struct ColmapImage {
  int image_id = 0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // cam_from_world
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  int camera_id = 0;
  std::string name;
  std::vector<ColmapObservation> observations;

  // The 4x4 camera_from_world transform.
  Eigen::Matrix4d CameraFromWorld() const;
  void SetCameraFromWorld(const Eigen::Matrix4d& camera_from_world);
  // Camera centre in world coordinates.
  Eigen::Vector3d Centre() const;
};

struct ColmapPoint3D {
  int64_t point3d_id = 0;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Matrix<uint8_t, 3, 1> rgb = Eigen::Matrix<uint8_t, 3, 1>::Zero();
  double error = 0;                        // mean reprojection error in pixels
  std::vector<std::pair<int, int>> track;  // (image_id, point2d index)
};

struct ColmapModel {
  std::map<int, ColmapCamera> cameras;
  std::map<int, ColmapImage> images;
  std::map<int64_t, ColmapPoint3D> points;

  // The image with this name, or nullptr.
  const ColmapImage* FindImage(const std::string& name) const;
  // Mean of the points' reprojection errors (0 without points).
  double MeanReprojectionError() const;
};

// Reads cameras.txt, images.txt and points3D.txt from `dir`; throws
// InputError naming the file and line on malformed content.
ColmapModel ReadColmapTextModel(const std::filesystem::path& dir);
// Writes the three files into `dir` (created), each atomically.
void WriteColmapTextModel(const std::filesystem::path& dir, const ColmapModel& model);

// COLMAP puts the centre of the top-left pixel at (0.5, 0.5); headfit (like
// OpenCV and the landmarks) at (0, 0). Principal points and keypoints shift
// by this much between the two.
inline constexpr double kColmapPixelOffset = 0.5;
CameraIntrinsics IntrinsicsFromColmap(const ColmapCamera& camera);  // -> headfit pixels
ColmapCamera PinholeToColmap(int camera_id, const CameraIntrinsics& intrinsics);

// 4x4 from a rotation and translation, and its rigid inverse.
Eigen::Matrix4d MakeTransform(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation);
Eigen::Matrix4d RigidInverse(const Eigen::Matrix4d& transform);

}  // namespace headfit

#endif  // HEADFIT_CALIBRATION_COLMAP_MODEL_H_
