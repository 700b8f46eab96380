// The "format" tag of headfit's JSON files: "<name>/<version>", e.g.
// "headfit-cameras/1". Every typed reader checks it, so that a file of
// another kind or of a newer headfit is refused with a message that names
// the file and both tags instead of being half-read into wrong values.
#ifndef HEADFIT_CORE_FILE_FORMAT_H_
#define HEADFIT_CORE_FILE_FORMAT_H_

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace headfit {

struct FileFormat {
  std::string name;  // "headfit-cameras"
  int version = 0;   // the newest version this headfit reads (and writes)
  // Other names a file of this schema was once written under (a tag that
  // used to label two schemas): accepted on read, never written.
  std::vector<std::string> old_names;

  std::string Tag() const { return name + "/" + std::to_string(version); }
};

// Checks json["format"] against `format` and returns the file's version.
// Throws InputError naming `path`, the tag found and the one expected when
// the tag is missing or not a string, names another kind of file, or has a
// version newer than format.version.
int CheckFileFormat(const nlohmann::json& json, const std::filesystem::path& path,
                    const FileFormat& format);

// The value of a required key of `object`; InputError naming `path`, the
// place (`where`, e.g. "image 'a.jpg'"; empty at the top level) and the key
// when it is missing.
const nlohmann::json& RequiredField(const nlohmann::json& object, const std::string& key,
                                    const std::filesystem::path& path, const std::string& where);

// The two landmark files. Both were once tagged "headfit-landmarks/1"; the
// tags live here because models/ (bindings) and calibration/ (per-photo
// landmarks) must each recognise the other's file to refuse it clearly.
//
// Per-photo 2D landmarks, WORK/landmarks/landmarks.json and
// WORK/reconstruct/landmarks.json: {"images": {name: {...}}}.
extern const FileFormat kImageLandmarksFormat;  // headfit-image-landmarks/1
// A model's landmark binding (models/landmarks_io.h, sample_data/model/,
// configs/lad_landmarks.json): {"landmarks": [{"ibug", "vertex" | "face"}]}.
extern const FileFormat kLandmarkBindingFormat;  // headfit-landmarks/1

// Per-photo landmarks: the tag is required; the old "headfit-landmarks/1" is
// accepted when the file has the per-photo "images" object. InputError
// naming the file and both tags for a binding or another kind of file.
void CheckImageLandmarksFormat(const nlohmann::json& json, const std::filesystem::path& path);
// A binding: untagged files are accepted (hand-written model folders have
// none); per-photo landmarks, old- or new-tagged, are refused naming the
// file and both tags.
void CheckLandmarkBindingFormat(const nlohmann::json& json, const std::filesystem::path& path);

}  // namespace headfit

#endif  // HEADFIT_CORE_FILE_FORMAT_H_
