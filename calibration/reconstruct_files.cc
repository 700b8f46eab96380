#include "calibration/reconstruct_files.h"

#include <cmath>
#include <limits>
#include <set>

#include "core/error.h"
#include "core/file_util.h"
#include "core/statistics.h"

namespace headfit {

const FileFormat kCamerasFormat{"headfit-cameras", 1, {}};
const FileFormat kLandmarks3dFormat{"headfit-landmarks3d", 1, {}};

namespace {

using Json = nlohmann::json;
namespace fs = std::filesystem;

// A file's place for messages: "PATH: WHERE: ".
std::string Place(const fs::path& path, const std::string& where) {
  return path.string() + ": " + (where.empty() ? "" : where + ": ");
}

double RequiredNumber(const Json& object, const std::string& key, const fs::path& path,
                      const std::string& where) {
  const Json& value = RequiredField(object, key, path, where);
  if (!value.is_number()) {
    throw InputError(Place(path, where) + "\"" + key + "\" must be a number, not " + value.dump());
  }
  return value.get<double>();
}

int RequiredInt(const Json& object, const std::string& key, const fs::path& path,
                const std::string& where) {
  const Json& value = RequiredField(object, key, path, where);
  if (!value.is_number_integer()) {
    throw InputError(Place(path, where) + "\"" + key + "\" must be an integer, not " +
                     value.dump());
  }
  return value.get<int>();
}

// Optional keys: absent or null is the default; a value of the wrong type
// is still an error, since it means the file is not what it claims.
template <typename T>
std::optional<T> OptionalValue(const Json& object, const std::string& key, const fs::path& path,
                               const std::string& where) {
  if (!object.contains(key) || object[key].is_null()) return std::nullopt;
  const Json& value = object[key];
  const bool ok = std::is_same_v<T, std::string> ? value.is_string()
                  : std::is_same_v<T, bool>      ? value.is_boolean()
                  : std::is_integral_v<T>        ? value.is_number_integer()
                                                 : value.is_number();
  if (!ok) throw InputError(Place(path, where) + "\"" + key + "\" has the wrong type");
  return value.get<T>();
}

std::vector<std::string> OptionalNames(const Json& object, const std::string& key,
                                       const fs::path& path, const std::string& where) {
  std::vector<std::string> names;
  if (!object.contains(key) || object[key].is_null()) return names;
  const Json& list = object[key];
  if (!list.is_array()) throw InputError(Place(path, where) + "\"" + key + "\" must be a list");
  for (const Json& name : list) {
    if (!name.is_string()) {
      throw InputError(Place(path, where) + "\"" + key + "\" must hold names, not " + name.dump());
    }
    names.push_back(name.get<std::string>());
  }
  return names;
}

Eigen::Matrix4d ReadMatrix4d(const Json& json, const fs::path& path, const std::string& where,
                             const std::string& key) {
  if (!json.is_array() || json.size() != 4) {
    throw InputError(Place(path, where) + key + " must be 4 rows");
  }
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    if (!json[r].is_array() || json[r].size() != 4) {
      throw InputError(Place(path, where) + key + " row " + std::to_string(r) +
                       " must have 4 numbers");
    }
    for (int c = 0; c < 4; ++c) {
      if (!json[r][c].is_number()) {
        throw InputError(Place(path, where) + key + " row " + std::to_string(r) +
                         " must have 4 numbers");
      }
      m(r, c) = json[r][c].get<double>();
    }
  }
  if (!m.allFinite()) throw InputError(Place(path, where) + key + " is not finite");
  return m;
}

Json MatrixJson(const Eigen::Matrix4d& m) {
  Json rows = Json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

Json Vector3Json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

std::optional<Eigen::Vector3d> OptionalVector3(const Json& object, const std::string& key,
                                               const fs::path& path, const std::string& where) {
  if (!object.contains(key) || object[key].is_null()) return std::nullopt;
  const Json& v = object[key];
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() ||
      !v[2].is_number()) {
    throw InputError(Place(path, where) + "\"" + key + "\" must be 3 numbers or null");
  }
  const Eigen::Vector3d p(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
  if (!p.allFinite()) throw InputError(Place(path, where) + "\"" + key + "\" is not finite");
  return p;
}

// A double as headfit writes one: NaN and infinities become null.
Json NumberOrNull(double value) { return std::isfinite(value) ? Json(value) : Json(); }

CameraEntry ReadCameraEntry(const Json& entry, const fs::path& path, const std::string& name) {
  const std::string where = "image '" + name + "'";
  if (!entry.is_object()) throw InputError(Place(path, where) + "must be an object");
  CameraEntry camera;
  const Json& registered = RequiredField(entry, "registered", path, where);
  if (!registered.is_boolean()) {
    throw InputError(Place(path, where) + "\"registered\" must be true or false");
  }
  camera.registered = registered.get<bool>();
  if (!camera.registered) return camera;
  camera.width = RequiredInt(entry, "width", path, where);
  camera.height = RequiredInt(entry, "height", path, where);
  camera.fx = RequiredNumber(entry, "fx", path, where);
  camera.fy = RequiredNumber(entry, "fy", path, where);
  camera.cx = RequiredNumber(entry, "cx", path, where);
  camera.cy = RequiredNumber(entry, "cy", path, where);
  if (!(camera.fx > 0 && camera.fy > 0) || !std::isfinite(camera.fx) || !std::isfinite(camera.fy) ||
      !std::isfinite(camera.cx) || !std::isfinite(camera.cy)) {
    throw InputError(Place(path, where) + "bad intrinsics (fx, fy must be > 0)");
  }
  if (entry.contains("distortion") && !entry["distortion"].is_null()) {
    const Json& d = entry["distortion"];
    const std::string at = where + ": distortion";
    if (!d.is_object()) throw InputError(Place(path, at) + "must be an object");
    camera.k1 = OptionalValue<double>(d, "k1", path, at).value_or(0.0);
    camera.k2 = OptionalValue<double>(d, "k2", path, at).value_or(0.0);
    camera.p1 = OptionalValue<double>(d, "p1", path, at).value_or(0.0);
    camera.p2 = OptionalValue<double>(d, "p2", path, at).value_or(0.0);
  }
  camera.camera_from_world = ReadMatrix4d(RequiredField(entry, "camera_from_world", path, where),
                                          path, where, "camera_from_world");
  const auto centre = OptionalVector3(entry, "centre", path, where);
  if (centre) {
    camera.centre = *centre;
  } else {
    const Eigen::Matrix3d r = camera.camera_from_world.topLeftCorner<3, 3>();
    camera.centre = -r.transpose() * camera.camera_from_world.topRightCorner<3, 1>();
  }
  camera.colmap_camera_model =
      OptionalValue<std::string>(entry, "colmap_camera_model", path, where);
  camera.colmap_camera_id = OptionalValue<int>(entry, "colmap_camera_id", path, where);
  camera.num_observations = OptionalValue<int>(entry, "num_observations", path, where);
  return camera;
}

Json CameraEntryJson(const CameraEntry& camera) {
  if (!camera.registered) return {{"registered", false}};
  Json entry = {
      {"registered", true},
      {"width", camera.width},
      {"height", camera.height},
      {"fx", camera.fx},
      {"fy", camera.fy},
      {"cx", camera.cx},
      {"cy", camera.cy},
      {"distortion", {{"k1", camera.k1}, {"k2", camera.k2}, {"p1", camera.p1}, {"p2", camera.p2}}},
      {"camera_from_world", MatrixJson(camera.camera_from_world)},
      {"centre", Vector3Json(camera.centre)}};
  if (camera.colmap_camera_model) entry["colmap_camera_model"] = *camera.colmap_camera_model;
  if (camera.colmap_camera_id) entry["colmap_camera_id"] = *camera.colmap_camera_id;
  if (camera.num_observations) entry["num_observations"] = *camera.num_observations;
  return entry;
}

}  // namespace

bool CameraEntry::operator==(const CameraEntry& o) const {
  return registered == o.registered && width == o.width && height == o.height && fx == o.fx &&
         fy == o.fy && cx == o.cx && cy == o.cy && k1 == o.k1 && k2 == o.k2 && p1 == o.p1 &&
         p2 == o.p2 && camera_from_world == o.camera_from_world && centre == o.centre &&
         colmap_camera_model == o.colmap_camera_model && colmap_camera_id == o.colmap_camera_id &&
         num_observations == o.num_observations;
}

bool CamerasFile::Metric() const {
  if (!scale.is_object()) return false;
  if (scale.contains("metric") && scale["metric"].is_boolean()) return scale["metric"].get<bool>();
  if (scale.contains("method") && scale["method"].is_string()) {
    return scale["method"].get<std::string>() != "free";
  }
  return false;
}

bool CamerasFile::operator==(const CamerasFile& o) const {
  const auto same_number = [](double a, double b) {
    return a == b || (std::isnan(a) && std::isnan(b));
  };
  return pixel_convention == o.pixel_convention && mode == o.mode && images == o.images &&
         num_images == o.num_images && num_registered == o.num_registered &&
         unregistered == o.unregistered && num_points == o.num_points &&
         same_number(mean_reprojection_error, o.mean_reprojection_error) &&
         landmark_tracks == o.landmark_tracks && camera_sharing == o.camera_sharing &&
         scale == o.scale && colmap_model == o.colmap_model;
}

CamerasFile ReadCamerasFile(const fs::path& path) {
  const Json json = ReadJsonFile(path);
  CheckFileFormat(json, path, kCamerasFormat);
  CamerasFile file;
  const Json& images = RequiredField(json, "images", path, "");
  if (!images.is_object()) throw InputError(Place(path, "") + "\"images\" must be an object");
  for (const auto& [name, entry] : images.items()) {
    file.images[name] = ReadCameraEntry(entry, path, name);
  }
  file.pixel_convention = OptionalValue<std::string>(json, "pixel_convention", path, "")
                              .value_or(file.pixel_convention);
  file.mode = OptionalValue<std::string>(json, "mode", path, "").value_or(file.mode);
  if (file.mode != "sfm" && file.mode != "known-rig") {
    throw InputError(Place(path, "") + "\"mode\" is \"" + file.mode +
                     "\", not \"sfm\" or \"known-rig\"");
  }
  file.num_images = OptionalValue<int>(json, "num_images", path, "")
                        .value_or(static_cast<int>(file.images.size()));
  int registered = 0;
  for (const auto& [name, camera] : file.images) registered += camera.registered ? 1 : 0;
  file.num_registered = OptionalValue<int>(json, "num_registered", path, "").value_or(registered);
  file.unregistered = OptionalNames(json, "unregistered", path, "");
  file.num_points = OptionalValue<int>(json, "num_points", path, "").value_or(0);
  file.mean_reprojection_error = OptionalValue<double>(json, "mean_reprojection_error", path, "")
                                     .value_or(std::numeric_limits<double>::quiet_NaN());
  file.landmark_tracks = json.value("landmark_tracks", Json());
  file.camera_sharing = json.value("camera_sharing", Json());
  file.scale = json.value("scale", Json());
  file.colmap_model = OptionalValue<std::string>(json, "colmap_model", path, "").value_or("");
  return file;
}

Json CamerasFileToJson(const CamerasFile& file) {
  Json images = Json::object();
  for (const auto& [name, camera] : file.images) images[name] = CameraEntryJson(camera);
  return Json{{"format", kCamerasFormat.Tag()},
              {"pixel_convention", file.pixel_convention},
              {"mode", file.mode},
              {"images", images},
              {"num_images", file.num_images},
              {"num_registered", file.num_registered},
              {"unregistered", file.unregistered},
              {"num_points", file.num_points},
              {"mean_reprojection_error", NumberOrNull(file.mean_reprojection_error)},
              {"landmark_tracks", file.landmark_tracks},
              {"camera_sharing", file.camera_sharing},
              {"scale", file.scale},
              {"colmap_model", file.colmap_model}};
}

void WriteCamerasFile(const fs::path& path, const CamerasFile& file) {
  WriteJsonFile(path, CamerasFileToJson(file));
}

bool Landmark3dEntry::operator==(const Landmark3dEntry& o) const {
  return ibug == o.ibug && xyz == o.xyz && num_views == o.num_views && views == o.views &&
         rejected_views == o.rejected_views && reprojection_error_px == o.reprojection_error_px &&
         failure == o.failure;
}

std::vector<std::optional<Eigen::Vector3d>> Landmarks3dFile::Positions() const {
  std::vector<std::optional<Eigen::Vector3d>> out(68);
  for (const Landmark3dEntry& entry : landmarks) {
    if (entry.ibug >= 1 && entry.ibug <= 68) out[entry.ibug - 1] = entry.xyz;
  }
  return out;
}

bool Landmarks3dFile::operator==(const Landmarks3dFile& o) const {
  return scheme == o.scheme && units == o.units && num_triangulated == o.num_triangulated &&
         median_error_px_as_detected == o.median_error_px_as_detected && landmarks == o.landmarks;
}

Landmarks3dFile ReadLandmarks3dFile(const fs::path& path) {
  const Json json = ReadJsonFile(path);
  CheckFileFormat(json, path, kLandmarks3dFormat);
  Landmarks3dFile file;
  file.scheme = OptionalValue<std::string>(json, "scheme", path, "").value_or(file.scheme);
  if (file.scheme != "ibug68") {
    throw InputError(Place(path, "") + "landmark scheme \"" + file.scheme + "\", not \"ibug68\"");
  }
  file.units = OptionalValue<std::string>(json, "units", path, "").value_or(file.units);
  file.median_error_px_as_detected =
      OptionalValue<double>(json, "median_error_px_as_detected", path, "");
  const Json& list = RequiredField(json, "landmarks", path, "");
  if (!list.is_array()) throw InputError(Place(path, "") + "\"landmarks\" must be a list");
  std::set<int> seen;
  int triangulated = 0;
  for (size_t k = 0; k < list.size(); ++k) {
    const Json& e = list[k];
    const std::string where = "landmark " + std::to_string(k);
    if (!e.is_object()) throw InputError(Place(path, where) + "must be an object");
    Landmark3dEntry entry;
    entry.ibug = RequiredInt(e, "ibug", path, where);
    if (entry.ibug < 1 || entry.ibug > 68) {
      throw InputError(Place(path, where) + "iBUG index " + std::to_string(entry.ibug) +
                       " outside 1..68");
    }
    if (!seen.insert(entry.ibug).second) {
      throw InputError(Place(path, where) + "iBUG " + std::to_string(entry.ibug) + " twice");
    }
    RequiredField(e, "xyz", path, where);  // null when not triangulated, but always there
    entry.xyz = OptionalVector3(e, "xyz", path, where);
    triangulated += entry.xyz ? 1 : 0;
    entry.views = OptionalNames(e, "views", path, where);
    entry.rejected_views = OptionalNames(e, "rejected_views", path, where);
    entry.num_views = OptionalValue<int>(e, "num_views", path, where)
                          .value_or(entry.xyz ? static_cast<int>(entry.views.size()) : 0);
    entry.reprojection_error_px = OptionalValue<double>(e, "reprojection_error_px", path, where);
    entry.failure = OptionalValue<std::string>(e, "failure", path, where).value_or("");
    file.landmarks.push_back(entry);
  }
  file.num_triangulated =
      OptionalValue<int>(json, "num_triangulated", path, "").value_or(triangulated);
  return file;
}

void WriteLandmarks3dFile(const fs::path& path, const Landmarks3dFile& file) {
  Json list = Json::array();
  for (const Landmark3dEntry& l : file.landmarks) {
    Json entry = {{"index", l.ibug - 1},
                  {"ibug", l.ibug},
                  {"num_views", l.num_views},
                  {"views", l.views},
                  {"rejected_views", l.rejected_views},
                  {"reprojection_error_px",
                   l.reprojection_error_px ? Json(*l.reprojection_error_px) : Json()}};
    if (l.xyz) {
      entry["xyz"] = Vector3Json(*l.xyz);
    } else {
      entry["xyz"] = nullptr;
      entry["failure"] = l.failure;
    }
    list.push_back(entry);
  }
  WriteJsonFile(
      path,
      Json{{"format", kLandmarks3dFormat.Tag()},
           {"scheme", file.scheme},
           {"units", file.units},
           {"num_triangulated", file.num_triangulated},
           {"median_error_px_as_detected",
            file.median_error_px_as_detected ? Json(*file.median_error_px_as_detected) : Json()},
           {"landmarks", list}});
}

std::optional<double> MedianLandmarkTriangulationErrorPx(std::vector<double> rms_errors_px) {
  return UpperMedian(std::move(rms_errors_px));
}

std::optional<double> MedianLandmarkTriangulationErrorPx(const Landmarks3dFile& file) {
  std::vector<double> errors;
  for (const Landmark3dEntry& entry : file.landmarks) {
    if (entry.reprojection_error_px) errors.push_back(*entry.reprojection_error_px);
  }
  return MedianLandmarkTriangulationErrorPx(std::move(errors));
}

}  // namespace headfit
