#include "core/file_format.h"

#include <algorithm>
#include <cctype>

#include "core/error.h"

namespace headfit {

int CheckFileFormat(const nlohmann::json& json, const std::filesystem::path& path,
                    const FileFormat& format) {
  const std::string source = path.string();
  const std::string expected = "expected \"" + format.Tag() + "\"";
  if (!json.is_object() || !json.contains("format")) {
    throw InputError(source + ": no \"format\" tag (" + expected + ")");
  }
  if (!json["format"].is_string()) {
    throw InputError(source + ": \"format\" is " + json["format"].dump() + ", not a string (" +
                     expected + ")");
  }
  const std::string tag = json["format"].get<std::string>();
  const size_t slash = tag.rfind('/');
  const std::string name = slash == std::string::npos ? tag : tag.substr(0, slash);
  const std::string digits = slash == std::string::npos ? "" : tag.substr(slash + 1);
  const bool known_name =
      name == format.name ||
      std::find(format.old_names.begin(), format.old_names.end(), name) != format.old_names.end();
  if (!known_name) {
    throw InputError(source + ": format \"" + tag + "\" is not this kind of file (" + expected +
                     ")");
  }
  const bool numeric = !digits.empty() && digits.size() < 9 &&
                       std::all_of(digits.begin(), digits.end(),
                                   [](unsigned char c) { return std::isdigit(c) != 0; });
  if (!numeric || std::stoi(digits) < 1) {
    throw InputError(source + ": format \"" + tag + "\" has no version number (" + expected + ")");
  }
  const int version = std::stoi(digits);
  if (version > format.version) {
    throw InputError(source + ": format \"" + tag + "\" is version " + std::to_string(version) +
                     "; this headfit reads up to version " + std::to_string(format.version) + " (" +
                     expected + "); was it written by a newer headfit?");
  }
  return version;
}

const nlohmann::json& RequiredField(const nlohmann::json& object, const std::string& key,
                                    const std::filesystem::path& path, const std::string& where) {
  if (!object.is_object() || !object.contains(key)) {
    throw InputError(path.string() + ": " + (where.empty() ? "" : where + ": ") +
                     "missing required field \"" + key + "\"");
  }
  return object[key];
}

const FileFormat kImageLandmarksFormat{"headfit-image-landmarks", 1, {"headfit-landmarks"}};
const FileFormat kLandmarkBindingFormat{"headfit-landmarks", 1, {}};

namespace {

bool HasImagesObject(const nlohmann::json& json) {
  return json.is_object() && json.contains("images") && json["images"].is_object();
}

std::string TagOf(const nlohmann::json& json) {
  return json.is_object() && json.contains("format") && json["format"].is_string()
             ? json["format"].get<std::string>()
             : "";
}

}  // namespace

void CheckImageLandmarksFormat(const nlohmann::json& json, const std::filesystem::path& path) {
  const std::string tag = TagOf(json);
  if (tag.rfind(kLandmarkBindingFormat.name + "/", 0) == 0 && !HasImagesObject(json)) {
    throw InputError(path.string() + ": format \"" + tag +
                     "\" without an \"images\" object is a model's landmark binding, not "
                     "per-photo landmarks (expected \"" +
                     kImageLandmarksFormat.Tag() + "\")");
  }
  CheckFileFormat(json, path, kImageLandmarksFormat);
}

void CheckLandmarkBindingFormat(const nlohmann::json& json, const std::filesystem::path& path) {
  const std::string tag = TagOf(json);
  const bool per_photo_tag = tag.rfind(kImageLandmarksFormat.name + "/", 0) == 0;
  const bool old_per_photo = !per_photo_tag && HasImagesObject(json) &&
                             !(json.contains("landmarks") && json["landmarks"].is_array());
  if (per_photo_tag || old_per_photo) {
    const std::string what = per_photo_tag ? "format \"" + tag + "\""
                             : tag.empty()
                                 ? std::string("an untagged file with an \"images\" object")
                                 : "format \"" + tag + "\" with an \"images\" object";
    throw InputError(path.string() + ": " + what +
                     " is per-photo landmarks (a landmarks stage's landmarks.json, \"" +
                     kImageLandmarksFormat.Tag() + "\"), not a model's landmark binding (\"" +
                     kLandmarkBindingFormat.Tag() + "\")");
  }
  if (json.is_object() && json.contains("format"))
    CheckFileFormat(json, path, kLandmarkBindingFormat);
}

}  // namespace headfit
