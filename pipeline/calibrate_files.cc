#include "pipeline/calibrate_files.h"

#include "core/error.h"
#include "core/file_util.h"
#include "render/camera.h"

namespace headfit {

const FileFormat kAlignmentFormat{"headfit-alignment", 1, {}};

namespace {

std::string RequiredString(const Json& json, const std::string& key,
                           const std::filesystem::path& path) {
  const Json& value = RequiredField(json, key, path, "");
  if (!value.is_string()) throw InputError(path.string() + ": \"" + key + "\" must be a string");
  return value.get<std::string>();
}

}  // namespace

bool AlignmentFile::operator==(const AlignmentFile& o) const {
  return world_from_model.scale == o.world_from_model.scale &&
         world_from_model.rotation == o.world_from_model.rotation &&
         world_from_model.translation == o.world_from_model.translation &&
         model_units == o.model_units && world_units == o.world_units && warnings == o.warnings &&
         diagnostics == o.diagnostics;
}

AlignmentFile ReadAlignmentFile(const std::filesystem::path& path) {
  const Json json = ReadJsonFile(path);
  CheckFileFormat(json, path, kAlignmentFormat);
  const std::string source = path.string();
  const Json& placement = RequiredField(json, "world_from_model", path, "");
  // The matrix the stages used to read (the "matrix" when there is one),
  // checked to be a similarity.
  const Eigen::Matrix4d matrix = SimilarityFromObject(placement, source, "world_from_model");
  for (const char* key : {"scale", "rotation", "translation"}) {
    RequiredField(placement, key, path, "world_from_model");
  }
  AlignmentFile file;
  Similarity& s = file.world_from_model;
  // SimilarityFromObject has checked the parts' shapes and types when there
  // is no matrix; with one, they are checked here.
  const Eigen::Matrix4d parts =
      SimilarityFromObject(Json{{"scale", placement["scale"]},
                                {"rotation", placement["rotation"]},
                                {"translation", placement["translation"]}},
                           source, "world_from_model");
  s.scale = placement["scale"].get<double>();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) s.rotation(r, c) = placement["rotation"][r][c].get<double>();
    s.translation[r] = placement["translation"][r].get<double>();
  }
  if ((matrix - parts).cwiseAbs().maxCoeff() > 1e-9 * (1.0 + parts.cwiseAbs().maxCoeff())) {
    throw InputError(source +
                     ": world_from_model.matrix disagrees with its scale, rotation and "
                     "translation");
  }
  file.model_units = RequiredString(json, "model_units", path);
  file.world_units = RequiredString(json, "world_units", path);
  if (json.contains("warnings") && !json["warnings"].is_null()) {
    const Json& warnings = json["warnings"];
    if (!warnings.is_array()) throw InputError(source + ": \"warnings\" must be a list");
    for (const Json& w : warnings) {
      if (!w.is_string()) throw InputError(source + ": \"warnings\" must hold strings");
      file.warnings.push_back(w.get<std::string>());
    }
  }
  file.diagnostics = json.value("diagnostics", Json::object());
  return file;
}

void WriteAlignmentFile(const std::filesystem::path& path, const AlignmentFile& file) {
  WriteJsonFile(path, Json{{"format", kAlignmentFormat.Tag()},
                           {"world_from_model", file.world_from_model.ToJson()},
                           {"model_units", file.model_units},
                           {"world_units", file.world_units},
                           {"warnings", file.warnings},
                           {"diagnostics", file.diagnostics}});
}

}  // namespace headfit
