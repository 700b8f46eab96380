#include "calibration/image_landmarks.h"

#include "core/error.h"
#include "core/file_format.h"
#include "core/file_util.h"

namespace headfit {

int ImageLandmarks::NumFound() const {
  int count = 0;
  for (const auto& point : points) count += point.has_value() ? 1 : 0;
  return count;
}

ImageLandmarks LandmarksFromJson(const Json& json, const std::string& source) {
  if (!json.is_object() || !json.contains("landmarks")) {
    throw InputError(source + ": expected an object with \"landmarks\"");
  }
  ImageLandmarks landmarks;
  const Json& points = json.at("landmarks");
  if (points.is_null()) return landmarks;  // no face found in this image
  if (!points.is_array() || points.size() != kNumLandmarks) {
    throw InputError(source + ": \"landmarks\" must be null or a list of 68 entries");
  }
  for (int i = 0; i < kNumLandmarks; ++i) {
    const Json& entry = points[i];
    if (entry.is_null()) continue;
    if (!entry.is_array() || entry.size() < 2 || entry.size() > 3 || !entry[0].is_number() ||
        !entry[1].is_number() || (entry.size() == 3 && !entry[2].is_number())) {
      throw InputError(source + ": landmark " + std::to_string(i) +
                       " must be [x, y], [x, y, confidence] or null");
    }
    Landmark2d point{{entry[0].get<double>(), entry[1].get<double>()},
                     entry.size() == 3 ? entry[2].get<double>() : 1.0};
    if (!point.xy.allFinite()) {
      throw InputError(source + ": landmark " + std::to_string(i) + " is not finite");
    }
    landmarks.points[i] = point;
  }
  landmarks.backend = json.value("backend", std::string());
  landmarks.detector = json.value("detector", std::string());
  if (json.contains("face_box") && json.at("face_box").is_array() &&
      json.at("face_box").size() == 4) {
    std::array<double, 4> box{};
    for (int k = 0; k < 4; ++k) box[k] = json.at("face_box")[k].get<double>();
    landmarks.face_box = box;
  }
  if (json.contains("silhouette")) {
    if (!json.at("silhouette").is_string()) {
      throw InputError(source + ": \"silhouette\" must be a path string");
    }
    landmarks.silhouette = json.at("silhouette").get<std::string>();
  }
  return landmarks;
}

Json LandmarksToJson(const ImageLandmarks& landmarks) {
  Json json = Json::object();
  if (landmarks.Empty()) {
    json["landmarks"] = nullptr;
  } else {
    Json points = Json::array();
    for (const auto& point : landmarks.points) {
      if (point) {
        points.push_back({point->xy.x(), point->xy.y(), point->confidence});
      } else {
        points.push_back(nullptr);
      }
    }
    json["landmarks"] = points;
  }
  json["num_found"] = landmarks.NumFound();
  json["backend"] = landmarks.backend;
  json["detector"] = landmarks.detector;
  if (landmarks.face_box) {
    json["face_box"] = *landmarks.face_box;
  } else {
    json["face_box"] = nullptr;
  }
  if (!landmarks.silhouette.empty()) json["silhouette"] = landmarks.silhouette;
  return json;
}

std::map<std::string, ImageLandmarks> ImageLandmarksFile::Landmarks() const {
  std::map<std::string, ImageLandmarks> result;
  for (const auto& [name, entry] : images) result[name] = entry.landmarks;
  return result;
}

namespace {

std::optional<int> OptionalSize(const Json& entry, const std::string& key,
                                const std::string& source) {
  if (!entry.contains(key) || entry[key].is_null()) return std::nullopt;
  if (!entry[key].is_number_integer()) {
    throw InputError(source + ": \"" + key + "\" must be an integer, not " + entry[key].dump());
  }
  return entry[key].get<int>();
}

std::string OptionalString(const Json& json, const std::string& key, const std::string& fallback,
                           const std::filesystem::path& path) {
  if (!json.contains(key) || json[key].is_null()) return fallback;
  if (!json[key].is_string())
    throw InputError(path.string() + ": \"" + key + "\" must be a string");
  return json[key].get<std::string>();
}

}  // namespace

ImageLandmarksFile ReadImageLandmarksFile(const std::filesystem::path& path) {
  const Json json = ReadJsonFile(path);
  CheckImageLandmarksFormat(json, path);
  if (!json.contains("images") || !json.at("images").is_object()) {
    throw InputError(path.string() + ": expected {\"images\": {name: {...}}}");
  }
  ImageLandmarksFile file;
  file.scheme = OptionalString(json, "scheme", file.scheme, path);
  file.coordinates = OptionalString(json, "coordinates", file.coordinates, path);
  if (json.contains("guided_by_geometry") && !json["guided_by_geometry"].is_null()) {
    if (!json["guided_by_geometry"].is_boolean()) {
      throw InputError(path.string() + ": \"guided_by_geometry\" must be true or false");
    }
    file.guided_by_geometry = json["guided_by_geometry"].get<bool>();
  }
  for (const auto& [name, entry] : json.at("images").items()) {
    const std::string source = path.string() + ": image '" + name + "'";
    ImageLandmarksEntry& photo = file.images[name];
    photo.landmarks = LandmarksFromJson(entry, source);
    photo.width = OptionalSize(entry, "width", source);
    photo.height = OptionalSize(entry, "height", source);
  }
  return file;
}

void WriteImageLandmarksFile(const std::filesystem::path& path, const ImageLandmarksFile& file) {
  Json images = Json::object();
  for (const auto& [name, photo] : file.images) {
    Json entry = LandmarksToJson(photo.landmarks);
    if (photo.width) entry["width"] = *photo.width;
    if (photo.height) entry["height"] = *photo.height;
    images[name] = entry;
  }
  Json json = {{"format", kImageLandmarksFormat.Tag()},
               {"scheme", file.scheme},
               {"coordinates", file.coordinates},
               {"images", images}};
  if (file.guided_by_geometry) json["guided_by_geometry"] = *file.guided_by_geometry;
  WriteJsonFile(path, json);
}

std::map<std::string, ImageLandmarks> ReadLandmarksFile(const std::filesystem::path& path) {
  return ReadImageLandmarksFile(path).Landmarks();
}

}  // namespace headfit
