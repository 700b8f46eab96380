#include "calibration/colmap_model.h"

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {

Eigen::Vector2d CameraIntrinsics::Distort(const Eigen::Vector2d& n) const {
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + k1 * r2 + k2 * r2 * r2;
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
          y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

Eigen::Vector2d CameraIntrinsics::Project(const Eigen::Vector3d& point_camera) const {
  const Eigen::Vector2d d = Distort(point_camera.head<2>() / point_camera.z());
  return {fx * d.x() + cx, fy * d.y() + cy};
}

Eigen::Vector2d CameraIntrinsics::Unproject(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  if (!HasDistortion()) return distorted;
  // Fixed-point iteration: n = distorted - (Distort(n) - n). Converges for
  // the mild distortion of real lenses well inside the image.
  Eigen::Vector2d n = distorted;
  for (int iteration = 0; iteration < 50; ++iteration) {
    const Eigen::Vector2d next = distorted - (Distort(n) - n);
    if ((next - n).squaredNorm() < 1e-24) return next;
    n = next;
  }
  return n;
}

CameraIntrinsics ColmapCamera::RawIntrinsics() const {
  CameraIntrinsics k;
  k.width = width;
  k.height = height;
  auto need = [&](size_t count) {
    if (params.size() != count) {
      throw InputError("COLMAP camera " + std::to_string(camera_id) + " (" + model + ") has " +
                       std::to_string(params.size()) + " parameters, expected " +
                       std::to_string(count));
    }
  };
  if (model == "SIMPLE_PINHOLE") {
    need(3);
    k.fx = k.fy = params[0];
    k.cx = params[1];
    k.cy = params[2];
  } else if (model == "PINHOLE") {
    need(4);
    k.fx = params[0];
    k.fy = params[1];
    k.cx = params[2];
    k.cy = params[3];
  } else if (model == "SIMPLE_RADIAL" || model == "RADIAL") {
    need(model == "RADIAL" ? 5 : 4);
    k.fx = k.fy = params[0];
    k.cx = params[1];
    k.cy = params[2];
    k.k1 = params[3];
    if (model == "RADIAL") k.k2 = params[4];
  } else if (model == "OPENCV") {
    need(8);
    k.fx = params[0];
    k.fy = params[1];
    k.cx = params[2];
    k.cy = params[3];
    k.k1 = params[4];
    k.k2 = params[5];
    k.p1 = params[6];
    k.p2 = params[7];
  } else {
    throw InputError("COLMAP camera model '" + model +
                     "' is not supported (use SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL "
                     "or OPENCV: option reconstruct.camera_model)");
  }
  return k;
}

CameraIntrinsics IntrinsicsFromColmap(const ColmapCamera& camera) {
  CameraIntrinsics k = camera.RawIntrinsics();
  k.cx -= kColmapPixelOffset;
  k.cy -= kColmapPixelOffset;
  return k;
}

ColmapCamera PinholeToColmap(int camera_id, const CameraIntrinsics& k) {
  ColmapCamera camera;
  camera.camera_id = camera_id;
  camera.width = k.width;
  camera.height = k.height;
  if (k.HasDistortion()) {
    camera.model = "OPENCV";
    camera.params = {k.fx, k.fy, k.cx + kColmapPixelOffset, k.cy + kColmapPixelOffset, k.k1, k.k2,
                     k.p1, k.p2};
  } else {
    camera.model = "PINHOLE";
    camera.params = {k.fx, k.fy, k.cx + kColmapPixelOffset, k.cy + kColmapPixelOffset};
  }
  return camera;
}

Eigen::Matrix4d MakeTransform(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation) {
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
  transform.topLeftCorner<3, 3>() = rotation;
  transform.topRightCorner<3, 1>() = translation;
  return transform;
}

Eigen::Matrix4d RigidInverse(const Eigen::Matrix4d& transform) {
  const Eigen::Matrix3d r = transform.topLeftCorner<3, 3>();
  return MakeTransform(r.transpose(), -r.transpose() * transform.topRightCorner<3, 1>());
}

Eigen::Matrix4d ColmapImage::CameraFromWorld() const {
  return MakeTransform(rotation.normalized().toRotationMatrix(), translation);
}

void ColmapImage::SetCameraFromWorld(const Eigen::Matrix4d& camera_from_world) {
  rotation = Eigen::Quaterniond(Eigen::Matrix3d(camera_from_world.topLeftCorner<3, 3>()));
  rotation.normalize();
  translation = camera_from_world.topRightCorner<3, 1>();
}

Eigen::Vector3d ColmapImage::Centre() const {
  return -(rotation.normalized().toRotationMatrix().transpose() * translation);
}

const ColmapImage* ColmapModel::FindImage(const std::string& name) const {
  for (const auto& [id, image] : images) {
    if (image.name == name) return &image;
  }
  return nullptr;
}

double ColmapModel::MeanReprojectionError() const {
  if (points.empty()) return 0;
  double sum = 0;
  for (const auto& [id, point] : points) sum += point.error;
  return sum / points.size();
}

namespace {

// Lines of a COLMAP text file with their numbers; comments are dropped but
// empty lines are kept (images.txt's observation line may be empty).
std::vector<std::pair<int, std::string>> DataLines(const std::filesystem::path& path) {
  std::istringstream stream(ReadFileToString(path));
  std::vector<std::pair<int, std::string>> lines;
  std::string line;
  int number = 0;
  while (std::getline(stream, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty() && line[0] == '#') continue;
    lines.emplace_back(number, line);
  }
  return lines;
}

bool IsBlank(const std::string& line) { return line.find_first_not_of(" \t") == std::string::npos; }

[[noreturn]] void Fail(const std::filesystem::path& path, int line, const std::string& problem) {
  throw InputError(path.string() + ":" + std::to_string(line) + ": " + problem);
}

}  // namespace

ColmapModel ReadColmapTextModel(const std::filesystem::path& dir) {
  ColmapModel model;
  const auto cameras_path = dir / "cameras.txt";
  for (const auto& [number, line] : DataLines(cameras_path)) {
    if (IsBlank(line)) continue;
    std::istringstream fields(line);
    ColmapCamera camera;
    if (!(fields >> camera.camera_id >> camera.model >> camera.width >> camera.height)) {
      Fail(cameras_path, number, "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]");
    }
    double value = 0;
    while (fields >> value) camera.params.push_back(value);
    if (!fields.eof()) Fail(cameras_path, number, "non-numeric camera parameter");
    model.cameras[camera.camera_id] = camera;
  }

  const auto images_path = dir / "images.txt";
  const auto image_lines = DataLines(images_path);
  for (size_t i = 0; i < image_lines.size(); ++i) {
    const auto& [number, line] = image_lines[i];
    if (IsBlank(line)) continue;
    std::istringstream fields(line);
    ColmapImage image;
    double qw, qx, qy, qz;
    if (!(fields >> image.image_id >> qw >> qx >> qy >> qz >> image.translation.x() >>
          image.translation.y() >> image.translation.z() >> image.camera_id)) {
      Fail(images_path, number, "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
    }
    std::getline(fields >> std::ws, image.name);
    if (image.name.empty()) Fail(images_path, number, "image without a name");
    image.rotation = Eigen::Quaterniond(qw, qx, qy, qz);
    if (std::abs(image.rotation.norm() - 1.0) > 1e-3) {
      Fail(images_path, number, "rotation quaternion is not unit length");
    }
    if (!model.cameras.count(image.camera_id)) {
      Fail(images_path, number,
           "camera " + std::to_string(image.camera_id) + " is not in cameras.txt");
    }
    // The next line holds the observations "X Y POINT3D_ID ..." (may be empty).
    if (i + 1 < image_lines.size()) {
      ++i;
      std::istringstream points(image_lines[i].second);
      double x, y;
      int64_t id;
      while (points >> x >> y >> id) image.observations.push_back({{x, y}, id});
      if (!points.eof()) Fail(images_path, image_lines[i].first, "malformed observation list");
    }
    model.images[image.image_id] = image;
  }

  const auto points_path = dir / "points3D.txt";
  for (const auto& [number, line] : DataLines(points_path)) {
    if (IsBlank(line)) continue;
    std::istringstream fields(line);
    ColmapPoint3D point;
    int r, g, b;
    if (!(fields >> point.point3d_id >> point.xyz.x() >> point.xyz.y() >> point.xyz.z() >> r >> g >>
          b >> point.error)) {
      Fail(points_path, number, "expected POINT3D_ID X Y Z R G B ERROR TRACK[]");
    }
    point.rgb = Eigen::Matrix<uint8_t, 3, 1>(r, g, b);
    int image_id, index;
    while (fields >> image_id >> index) point.track.emplace_back(image_id, index);
    if (!fields.eof()) Fail(points_path, number, "malformed track");
    model.points[point.point3d_id] = point;
  }
  return model;
}

void WriteColmapTextModel(const std::filesystem::path& dir, const ColmapModel& model) {
  std::filesystem::create_directories(dir);
  std::ostringstream cameras;
  cameras.precision(17);
  cameras << "# CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
  for (const auto& [id, camera] : model.cameras) {
    cameras << id << ' ' << camera.model << ' ' << camera.width << ' ' << camera.height;
    for (double p : camera.params) cameras << ' ' << p;
    cameras << '\n';
  }
  WriteFileAtomic(dir / "cameras.txt", cameras.str());

  std::ostringstream images;
  images.precision(17);
  images << "# IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
         << "# POINTS2D[] as (X, Y, POINT3D_ID)\n";
  for (const auto& [id, image] : model.images) {
    const Eigen::Quaterniond& q = image.rotation;
    images << id << ' ' << q.w() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' '
           << image.translation.x() << ' ' << image.translation.y() << ' ' << image.translation.z()
           << ' ' << image.camera_id << ' ' << image.name << '\n';
    for (size_t k = 0; k < image.observations.size(); ++k) {
      const auto& o = image.observations[k];
      images << (k ? " " : "") << o.xy.x() << ' ' << o.xy.y() << ' ' << o.point3d_id;
    }
    images << '\n';
  }
  WriteFileAtomic(dir / "images.txt", images.str());

  std::ostringstream points;
  points.precision(17);
  points << "# POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
  for (const auto& [id, point] : model.points) {
    points << id << ' ' << point.xyz.x() << ' ' << point.xyz.y() << ' ' << point.xyz.z() << ' '
           << int(point.rgb.x()) << ' ' << int(point.rgb.y()) << ' ' << int(point.rgb.z()) << ' '
           << point.error;
    for (const auto& [image_id, index] : point.track) points << ' ' << image_id << ' ' << index;
    points << '\n';
  }
  WriteFileAtomic(dir / "points3D.txt", points.str());
}

}  // namespace headfit
