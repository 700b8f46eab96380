#include "models/landmarks_io.h"

#include <cmath>
#include <set>
#include <string>

#include "core/error.h"
#include "core/file_format.h"
#include "core/file_util.h"

namespace headfit {

LandmarkMap ReadLandmarkMap(const std::filesystem::path& path, int num_vertices, int num_faces) {
  const Json json = ReadJsonFile(path);
  const std::string where = path.string();
  CheckLandmarkBindingFormat(json, path);
  if (!json.is_object() || !json.contains("landmarks") || !json["landmarks"].is_array()) {
    throw InputError(where + ": expected an object with a \"landmarks\" array");
  }
  LandmarkMap map;
  std::set<int> seen;
  int entry_index = 0;
  for (const Json& entry : json["landmarks"]) {
    const std::string at = where + ": landmarks[" + std::to_string(entry_index++) + "]";
    if (!entry.is_object() || !entry.contains("ibug") || !entry["ibug"].is_number_integer()) {
      throw InputError(at + ": needs an integer \"ibug\" index");
    }
    LandmarkBinding binding;
    binding.ibug_index = entry["ibug"].get<int>();
    if (binding.ibug_index < 1 || binding.ibug_index > 68) {
      throw InputError(at + ": ibug index " + std::to_string(binding.ibug_index) +
                       " is outside 1..68");
    }
    if (!seen.insert(binding.ibug_index).second) {
      throw InputError(at + ": ibug index " + std::to_string(binding.ibug_index) +
                       " appears twice");
    }
    if (entry.contains("vertex")) {
      if (!entry["vertex"].is_number_integer()) {
        throw InputError(at + ": \"vertex\" must be an integer");
      }
      binding.vertex = entry["vertex"].get<int>();
      if (binding.vertex < 0 || binding.vertex >= num_vertices) {
        throw InputError(at + ": vertex " + std::to_string(binding.vertex) +
                         " is out of range (mesh has " + std::to_string(num_vertices) +
                         " vertices)");
      }
    } else if (entry.contains("face")) {
      if (!entry["face"].is_number_integer() || !entry.contains("barycentric") ||
          !entry["barycentric"].is_array() || entry["barycentric"].size() != 3) {
        throw InputError(at +
                         ": a face binding needs an integer \"face\" and a "
                         "3-element \"barycentric\" array");
      }
      binding.face = entry["face"].get<int>();
      if (binding.face < 0 || binding.face >= num_faces) {
        throw InputError(at + ": face " + std::to_string(binding.face) +
                         " is out of range (mesh has " + std::to_string(num_faces) + " faces)");
      }
      double sum = 0.0;
      for (int c = 0; c < 3; ++c) {
        const Json& w = entry["barycentric"][static_cast<size_t>(c)];
        if (!w.is_number() || !std::isfinite(w.get<double>())) {
          throw InputError(at + ": barycentric weights must be finite numbers");
        }
        binding.barycentric[c] = w.get<double>();
        sum += binding.barycentric[c];
      }
      if (std::abs(sum - 1.0) > 1e-6) {
        throw InputError(at + ": barycentric weights sum to " + std::to_string(sum) + ", not 1");
      }
    } else {
      throw InputError(at + ": needs \"vertex\" or \"face\"");
    }
    map.bindings.push_back(binding);
  }
  return map;
}

void WriteLandmarkMap(const std::filesystem::path& path, const LandmarkMap& map) {
  Json list = Json::array();
  for (const LandmarkBinding& b : map.bindings) {
    Json entry = {{"ibug", b.ibug_index}};
    if (b.vertex >= 0) {
      entry["vertex"] = b.vertex;
    } else {
      entry["face"] = b.face;
      entry["barycentric"] = {b.barycentric[0], b.barycentric[1], b.barycentric[2]};
    }
    list.push_back(entry);
  }
  WriteJsonFile(path, Json{{"format", kLandmarkBindingFormat.Tag()}, {"landmarks", list}});
}

int IbugMirror(int i) {
  if (i >= 1 && i <= 17) return 18 - i;   // jaw
  if (i >= 18 && i <= 27) return 45 - i;  // brows: 18 <-> 27
  if (i >= 28 && i <= 31) return i;       // nose bridge
  if (i >= 32 && i <= 36) return 68 - i;  // nostrils: 32 <-> 36
  // Eyes: 37..42 (right) <-> 43..48 (left), corners 37 <-> 46, 40 <-> 43.
  static const int kEyes[12] = {46, 45, 44, 43, 48, 47, 40, 39, 38, 37, 42, 41};
  if (i >= 37 && i <= 48) return kEyes[i - 37];
  static const int kOuterMouth[12] = {55, 54, 53, 52, 51, 50, 49, 60, 59, 58, 57, 56};
  if (i >= 49 && i <= 60) return kOuterMouth[i - 49];
  static const int kInnerMouth[8] = {65, 64, 63, 62, 61, 68, 67, 66};
  if (i >= 61 && i <= 68) return kInnerMouth[i - 61];
  return i;
}

}  // namespace headfit
