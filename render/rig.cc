#include "render/rig.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string ViewName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "view_%03d.png", index);
  return name;
}

PinholeCamera BaseCamera(const RigOptions& options) {
  PinholeCamera camera;
  camera.width = options.width;
  camera.height = options.height;
  camera.fx = options.focal_mm / options.sensor_width_mm * options.width;
  camera.fy = camera.fx;
  // The image centre in 0-based pixel-centre coordinates.
  camera.cx = 0.5 * (options.width - 1);
  camera.cy = 0.5 * (options.height - 1);
  return camera;
}

}  // namespace

void RigOptions::Check() const {
  if (rig.empty()) throw InputError("option 'synth.rig': must be ring, dome or a file");
  if (views < 1 || views > 1000) throw InputError("option 'synth.views': must be in [1, 1000]");
  if (width < 16 || height < 16 || width > 16384 || height > 16384) {
    throw InputError("option 'synth.size': width and height must be in [16, 16384]");
  }
  if (!(focal_mm > 0.0)) throw InputError("option 'synth.focal_mm': must be > 0");
  if (!(sensor_width_mm > 0.0)) throw InputError("option 'synth.sensor_width_mm': must be > 0");
  if (!(ring_half_angle_deg >= 0.0 && ring_half_angle_deg <= 180.0)) {
    throw InputError("option 'synth.ring_half_angle_deg': must be in [0, 180]");
  }
  if (!(std::abs(ring_elevation_deg) < 89.0)) {
    throw InputError("option 'synth.ring_elevation_deg': must be in (-89, 89)");
  }
  if (dome_elevations_deg.empty()) {
    throw InputError("option 'synth.dome_elevations_deg': must not be empty");
  }
  for (double e : dome_elevations_deg) {
    if (!(std::abs(e) < 89.0)) {
      throw InputError("option 'synth.dome_elevations_deg': each must be in (-89, 89)");
    }
  }
  // Above 1 the photo is a close-up: forehead and chin leave the frame.
  if (!(fill > 0.05 && fill <= 3.0)) throw InputError("option 'synth.fill': must be in (0.05, 3]");
}

std::vector<RigView> MakeRig(const RigOptions& options, const Vertices& vertices,
                             const ModelFrame& frame) {
  options.Check();
  if (options.rig != "ring" && options.rig != "dome") return LoadRigFile(options.rig, options);
  if (vertices.rows() == 0) throw InputError("synth: the model mesh is empty");
  const Eigen::Vector3d up = frame.up.normalized();
  const Eigen::Vector3d forward = (frame.forward - frame.forward.dot(up) * up).normalized();
  const Eigen::Vector3d left = up.cross(forward);
  // Extents along the frame axes of the mesh being photographed.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (int v = 0; v < vertices.rows(); ++v) {
    const Eigen::Vector3d p = vertices.row(v).transpose();
    const Eigen::Vector3d f(p.dot(left), p.dot(up), p.dot(forward));
    lo = lo.cwiseMin(f);
    hi = hi.cwiseMax(f);
  }
  const Eigen::Vector3d mid = 0.5 * (lo + hi);
  const Eigen::Vector3d centre = mid.x() * left + mid.y() * up + mid.z() * forward;
  const double height = hi.y() - lo.y();
  const double across = std::max(hi.x() - lo.x(), hi.z() - lo.z());
  const PinholeCamera base = BaseCamera(options);
  // Distance from the centre: the head height spans `fill` of the image
  // height, and its widest horizontal extent stays inside 90% of the width.
  double distance = base.fy * height / (options.fill * options.height);
  distance = std::max(distance, base.fx * across / (0.9 * options.width));
  // The near side of the head is closer than the centre.
  distance += 0.25 * across;

  std::vector<double> elevations;
  if (options.rig == "ring") {
    elevations = {options.ring_elevation_deg};
  } else {
    elevations = options.dome_elevations_deg;
  }
  const int rings = static_cast<int>(elevations.size());
  std::vector<RigView> views;
  for (int r = 0; r < rings; ++r) {
    const int count = options.views / rings + (r < options.views % rings ? 1 : 0);
    const double elevation = elevations[r] * kPi / 180.0;
    for (int i = 0; i < count; ++i) {
      const double t = count == 1 ? 0.5 : static_cast<double>(i) / (count - 1);
      const double azimuth =
          (-options.ring_half_angle_deg + 2.0 * options.ring_half_angle_deg * t) * kPi / 180.0;
      const Eigen::Vector3d direction =
          std::cos(elevation) * (std::cos(azimuth) * forward + std::sin(azimuth) * left) +
          std::sin(elevation) * up;
      RigView view;
      view.name = ViewName(static_cast<int>(views.size()));
      view.camera = base;
      view.camera.camera_from_world = LookAt(centre + distance * direction, centre, up);
      views.push_back(view);
    }
  }
  return views;
}

std::vector<RigView> LoadRigFile(const std::string& path, const RigOptions& options) {
  const Json json = ReadJsonFile(path);
  const Json* list = &json;
  if (json.is_object() && json.contains("cameras")) list = &json["cameras"];
  if (!list->is_array() || list->empty()) {
    throw InputError(path + ": expected a non-empty list of cameras (or {\"cameras\": [...]})");
  }
  const PinholeCamera base = BaseCamera(options);
  std::vector<RigView> views;
  for (size_t i = 0; i < list->size(); ++i) {
    const Json& entry = (*list)[i];
    const std::string source = path + ": camera " + std::to_string(i);
    if (!entry.is_object()) throw InputError(source + ": must be an object");
    Json full = base.ToJson();
    for (const char* key : {"fx", "fy", "cx", "cy", "camera_from_world"}) {
      if (entry.contains(key)) full[key] = entry[key];
    }
    if (!entry.contains("camera_from_world")) {
      throw InputError(source + ": missing 'camera_from_world'");
    }
    RigView view;
    view.camera = PinholeCamera::FromJson(full, source);
    view.camera.width = options.width;
    view.camera.height = options.height;
    view.name = entry.contains("name") && entry["name"].is_string()
                    ? entry["name"].get<std::string>()
                    : ViewName(static_cast<int>(i));
    if (view.name.size() < 5 || view.name.substr(view.name.size() - 4) != ".png" ||
        view.name.find('/') != std::string::npos) {
      throw InputError(source + ": name must be a plain file name ending in .png");
    }
    views.push_back(view);
  }
  return views;
}

}  // namespace headfit
