#include "calibration/image_set.h"

#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/file_format.h"
#include "core/file_util.h"

namespace headfit {

const FileFormat kImagesFormat{"headfit-images", 1, {}};

bool ImageSet::AllPosesKnown() const {
  if (images.empty()) return false;
  for (const auto& image : images) {
    if (!image.intrinsics || !image.camera_from_world) return false;
  }
  return true;
}

const PhotoInfo* ImageSet::Find(const std::string& name) const {
  for (const auto& image : images) {
    if (image.name == name) return &image;
  }
  return nullptr;
}

void CheckPhotosUnchanged(const ImageSet& images) {
  for (const PhotoInfo& photo : images.images) {
    if (photo.sha256.empty()) continue;
    std::string now;
    try {
      now = Sha256OfFile(photo.source_path);
    } catch (const std::exception&) {
      now = "";  // gone or unreadable: changed all the same
    }
    if (now != photo.sha256) {
      throw InputError(photo.source_path.string() +
                       ": changed since the ingest stage read it (replaced or edited during "
                       "the run); run the same command again to start from the photos as they "
                       "are now");
    }
  }
}

CameraSharing PhotosShareOneCamera(const ImageSet& images) {
  if (images.images.empty()) return {true, "no photos"};
  const PhotoInfo& first = images.images.front();
  const auto size = [](const PhotoInfo& p) {
    return std::to_string(p.width) + "x" + std::to_string(p.height);
  };
  const auto camera = [](const PhotoInfo& p) {
    std::string text = p.camera_make + " " + p.camera_model;
    if (p.exif_focal_mm) {
      char focal[32];
      std::snprintf(focal, sizeof(focal), "%.4g", *p.exif_focal_mm);
      text += std::string(" at ") + focal + " mm";
    }
    return text;
  };
  for (const PhotoInfo& photo : images.images) {
    if (photo.width != first.width || photo.height != first.height) {
      return {false, "photos of different sizes (" + first.name + " " + size(first) + ", " +
                         photo.name + " " + size(photo) + ")"};
    }
    if (camera(photo) != camera(first)) {
      return {false, "EXIF names different cameras or zoom settings (" + first.name + ": " +
                         camera(first) + ", " + photo.name + ": " + camera(photo) + ")"};
    }
    if (photo.intrinsics.has_value() != first.intrinsics.has_value() ||
        (photo.intrinsics &&
         (photo.intrinsics->fx != first.intrinsics->fx ||
          photo.intrinsics->fy != first.intrinsics->fy ||
          photo.intrinsics->cx != first.intrinsics->cx ||
          photo.intrinsics->cy != first.intrinsics->cy))) {
      return {false, "the sidecar gives different intrinsics (" + first.name + ", " +
                         photo.name + ")"};
    }
  }
  const bool has_exif = !first.camera_make.empty() || !first.camera_model.empty() ||
                        first.exif_focal_mm.has_value();
  return {true, "all " + std::to_string(images.images.size()) + " photos are " + size(first) +
                    (has_exif ? " from " + camera(first) : " with no EXIF camera")};
}

Eigen::Matrix4d Matrix4dFromJson(const Json& json, const std::string& source) {
  Eigen::Matrix4d m;
  if (!json.is_array() || json.size() != 4) {
    throw InputError(source + ": expected a 4x4 matrix as 4 rows of 4 numbers");
  }
  for (int r = 0; r < 4; ++r) {
    if (!json[r].is_array() || json[r].size() != 4) {
      throw InputError(source + ": expected a 4x4 matrix as 4 rows of 4 numbers");
    }
    for (int c = 0; c < 4; ++c) {
      if (!json[r][c].is_number()) throw InputError(source + ": matrix entry is not a number");
      m(r, c) = json[r][c].get<double>();
    }
  }
  if (!m.allFinite()) throw InputError(source + ": matrix is not finite");
  return m;
}

Json Matrix4dToJson(const Eigen::Matrix4d& matrix) {
  Json rows = Json::array();
  for (int r = 0; r < 4; ++r) {
    rows.push_back({matrix(r, 0), matrix(r, 1), matrix(r, 2), matrix(r, 3)});
  }
  return rows;
}

ImageSet ReadImageSet(const std::filesystem::path& path) {
  const Json json = ReadJsonFile(path);
  try {
    CheckFileFormat(json, path, kImagesFormat);
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) + "; re-run `headfit ingest`");
  }
  ImageSet set;
  set.photos_dir = json.value("photos_dir", std::string());
  set.image_dir = json.value("image_dir", set.photos_dir.string());
  if (!json.contains("images") || !json.at("images").is_array()) {
    throw InputError(path.string() + ": \"images\" must be a list");
  }
  for (const Json& entry : json.at("images")) {
    PhotoInfo photo;
    photo.name = entry.value("name", std::string());
    const std::string source = path.string() + ": image '" + photo.name + "'";
    if (photo.name.empty()) throw InputError(path.string() + ": an image has no name");
    photo.path = entry.value("path", std::string());
    if (photo.path.empty()) photo.path = set.image_dir / photo.name;
    photo.source_path = entry.value("source_path", photo.path.string());
    photo.sha256 = entry.value("sha256", std::string());
    photo.width = entry.value("width", 0);
    photo.height = entry.value("height", 0);
    if (photo.width <= 0 || photo.height <= 0) throw InputError(source + ": bad width/height");
    if (entry.contains("focal_px") && entry.at("focal_px").is_number()) {
      photo.focal_px = entry.at("focal_px").get<double>();
    }
    if (entry.contains("fx") && entry.contains("fy") && entry.contains("cx") &&
        entry.contains("cy")) {
      CameraIntrinsics k;
      k.width = photo.width;
      k.height = photo.height;
      k.fx = entry.at("fx").get<double>();
      k.fy = entry.at("fy").get<double>();
      k.cx = entry.at("cx").get<double>();
      k.cy = entry.at("cy").get<double>();
      if (!(k.fx > 0 && k.fy > 0) || !std::isfinite(k.cx) || !std::isfinite(k.cy)) {
        throw InputError(source + ": bad intrinsics fx, fy, cx, cy");
      }
      photo.intrinsics = k;
      if (!photo.focal_px) photo.focal_px = 0.5 * (k.fx + k.fy);
    }
    if (entry.contains("exif") && entry.at("exif").is_object()) {
      const Json& exif = entry.at("exif");
      photo.camera_make = exif.value("make", std::string());
      photo.camera_model = exif.value("model", std::string());
      if (exif.contains("focal_mm") && exif.at("focal_mm").is_number()) {
        photo.exif_focal_mm = exif.at("focal_mm").get<double>();
      }
    }
    if (entry.contains("camera_from_world") && !entry.at("camera_from_world").is_null()) {
      photo.camera_from_world =
          Matrix4dFromJson(entry.at("camera_from_world"), source + ": camera_from_world");
      const Eigen::Matrix3d r = photo.camera_from_world->topLeftCorner<3, 3>();
      if ((r * r.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-4 || r.determinant() < 0) {
        throw InputError(source + ": camera_from_world is not a rigid transform");
      }
    }
    set.images.push_back(photo);
  }
  if (set.images.empty()) throw InputError(path.string() + ": no images");
  return set;
}

}  // namespace headfit
