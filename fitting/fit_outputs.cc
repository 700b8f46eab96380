#include "fitting/fit_outputs.h"

#include <algorithm>
#include <type_traits>

#include "core/error.h"
#include "core/file_util.h"
#include "core/mesh.h"
#include "models/lad_export.h"
#include "models/lad_model.h"

namespace headfit {

const FileFormat kFitParamsFormat{"headfit-params", 1, {}};

namespace {

using Json = nlohmann::json;

std::map<std::string, double> NumbersByName(const Json& json, const std::string& key,
                                            const std::filesystem::path& path, bool required) {
  std::map<std::string, double> numbers;
  if (!required && (!json.contains(key) || json[key].is_null())) return numbers;
  const Json& object = RequiredField(json, key, path, "");
  if (!object.is_object()) {
    throw InputError(path.string() + ": \"" + key + "\" must be an object {name: number}");
  }
  for (const auto& [name, value] : object.items()) {
    if (!value.is_number()) {
      throw InputError(path.string() + ": " + key + ": '" + name + "' must be a number, not " +
                       value.dump());
    }
    numbers[name] = value.get<double>();
  }
  return numbers;
}

template <typename T>
T OptionalNumber(const Json& json, const std::string& key, const std::filesystem::path& path) {
  if (!json.contains(key) || json[key].is_null()) return T{};
  const Json& value = json[key];
  if (!value.is_number() || (std::is_integral_v<T> && !value.is_number_integer())) {
    throw InputError(path.string() + ": \"" + key + "\" must be a number, not " + value.dump());
  }
  return value.get<T>();
}

}  // namespace

bool FitParamsFile::operator==(const FitParamsFile& o) const {
  return model == o.model && params == o.params && raw_values == o.raw_values && loss == o.loss &&
         solver == o.solver && iterations == o.iterations &&
         model_evaluations == o.model_evaluations && time_ms == o.time_ms &&
         identifiability == o.identifiability;
}

FitParamsFile MakeFitParamsFile(const HeadModel& model, const FitResult& result) {
  FitParamsFile file;
  file.model = model.Name();
  const auto& infos = model.Params();
  for (size_t k = 0; k < infos.size(); ++k) {
    const double alpha = result.alpha[static_cast<Eigen::Index>(k)];
    file.params[infos[k].name] = alpha;
    file.raw_values[infos[k].name] = infos[k].ToRaw(alpha);
    if (k < result.identifiability.size())
      file.identifiability[infos[k].name] = result.identifiability[k].ToJson();
  }
  file.loss = result.loss;
  file.solver = result.solver;
  file.iterations = result.iterations;
  file.model_evaluations = result.model_evaluations;
  file.time_ms = result.time_ms;
  return file;
}

Json FitParamsFileToJson(const FitParamsFile& file) {
  Json j;
  j["format"] = kFitParamsFormat.Tag();
  j["model"] = file.model;
  j["params"] = file.params;
  j["raw_values"] = file.raw_values;
  j["loss"] = file.loss;
  j["solver"] = file.solver;
  j["iterations"] = file.iterations;
  j["model_evaluations"] = file.model_evaluations;
  j["time_ms"] = file.time_ms;
  j["identifiability"] = file.identifiability;
  return j;
}

FitParamsFile ReadFitParamsFile(const std::filesystem::path& path) {
  const Json json = ReadJsonFile(path);
  if (!json.is_object()) throw InputError(path.string() + ": expected a JSON object");
  if (json.contains("format")) CheckFileFormat(json, path, kFitParamsFormat);
  FitParamsFile file;
  if (json.contains("model") && !json["model"].is_null()) {
    if (!json["model"].is_string())
      throw InputError(path.string() + ": \"model\" must be a string");
    file.model = json["model"].get<std::string>();
  }
  file.params = NumbersByName(json, "params", path, /*required=*/true);
  file.raw_values = NumbersByName(json, "raw_values", path, /*required=*/false);
  file.loss = OptionalNumber<double>(json, "loss", path);
  if (json.contains("solver") && json["solver"].is_string()) {
    file.solver = json["solver"].get<std::string>();
  }
  file.iterations = OptionalNumber<int>(json, "iterations", path);
  file.model_evaluations = OptionalNumber<int64_t>(json, "model_evaluations", path);
  file.time_ms = OptionalNumber<double>(json, "time_ms", path);
  file.identifiability = Json();
  if (json.contains("identifiability") && !json["identifiability"].is_null()) {
    if (!json["identifiability"].is_object()) {
      throw InputError(path.string() + ": \"identifiability\" must be an object");
    }
    file.identifiability = json["identifiability"];
  }
  return file;
}

void WriteFitParamsFile(const std::filesystem::path& path, const FitParamsFile& file) {
  WriteJsonFile(path, FitParamsFileToJson(file));
}

nlohmann::json FitSummaryJson(const HeadModel& model, const FitResult& result) {
  nlohmann::json s;
  s["model"] = model.Name();
  s["solver"] = result.solver;
  s["loss"] = result.loss;
  s["iterations"] = result.iterations;
  s["model_evaluations"] = result.model_evaluations;
  s["time_ms"] = result.time_ms;
  s["termination"] = result.termination;
  s["max_residual"] = result.residuals.size() > 0 ? result.residuals.maxCoeff() : 0.0;
  int unidentifiable = 0;
  for (const auto& id : result.identifiability) {
    if (!id.identifiable && !id.HasFlag("not_fitted")) ++unidentifiable;
  }
  s["unidentifiable_params"] = unidentifiable;
  s["pose_estimated"] = result.pose_estimated;
  return s;
}

void WriteFitOutputs(const std::filesystem::path& dir, const HeadModel& model,
                     const FitResult& result, const nlohmann::json& params_extra) {
  std::filesystem::create_directories(dir);
  // The tagged file, plus what the caller adds (the standalone fit's record
  // of its set-up), which the reader passes over.
  nlohmann::json params = FitParamsFileToJson(MakeFitParamsFile(model, result));
  params.update(params_extra);
  WriteJsonFile(dir / "params.json", params);

  Mesh fitted;
  fitted.vertices = result.fitted;
  fitted.faces = model.GetFaces();
  WriteMesh(dir / "fitted.obj", fitted);

  VertexAttributes residual_attr;
  residual_attr.scalars.emplace_back("residual", result.residuals);
  // Colour scale: 0 to the 99th percentile, so one outlier does not wash
  // out the map.
  double hi = 0.0;
  if (result.residuals.size() > 0) {
    std::vector<double> sorted(result.residuals.data(),
                               result.residuals.data() + result.residuals.size());
    const size_t idx = static_cast<size_t>(0.99 * static_cast<double>(sorted.size() - 1));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(idx), sorted.end());
    hi = sorted[idx];
  }
  if (!(hi > 0.0)) hi = 1.0;
  residual_attr.colors.resize(result.residuals.size(), 3);
  for (Eigen::Index i = 0; i < result.residuals.size(); ++i) {
    residual_attr.colors.row(i) = HeatmapColor(result.residuals[i], 0.0, hi);
  }
  WritePlyWithAttributes(dir / "residuals.ply", fitted, residual_attr);

  Mesh base;
  base.vertices = model.Evaluate(model.NeutralAlpha());
  base.faces = model.GetFaces();
  VertexAttributes weight_attr;
  weight_attr.scalars.emplace_back("nu", result.weights.nu);
  if (result.weights.region.size() == result.weights.nu.size()) {
    weight_attr.scalars.emplace_back("region", result.weights.region);
  }
  weight_attr.scalars.emplace_back("phi", result.weights.phi);
  const Eigen::VectorXd& omega = result.weights.omega;
  weight_attr.scalars.emplace_back("omega", omega);
  // Coloured by the vertex part nu * phi: the few landmark vertices' extra
  // weight would leave every other vertex at the bottom of the scale.
  Eigen::VectorXd vertex_part = omega;
  if (result.weights.landmark.size() == omega.size()) {
    weight_attr.scalars.emplace_back("landmark", result.weights.landmark);
    vertex_part -= result.weights.landmark;
  }
  const double shown_max = vertex_part.size() > 0 ? vertex_part.maxCoeff() : 1.0;
  weight_attr.colors.resize(omega.size(), 3);
  for (Eigen::Index i = 0; i < omega.size(); ++i) {
    weight_attr.colors.row(i) =
        HeatmapColor(vertex_part[i], 0.0, shown_max > 0.0 ? shown_max : 1.0);
  }
  WritePlyWithAttributes(dir / "weights.ply", base, weight_attr);

  // LAD models: the fit as a viewer archetype as well.
  if (const auto* lad = dynamic_cast<const LadModel*>(&model)) {
    WriteLadArchetype(dir / "archetype.xml", *lad, result.alpha, "headfit");
  }

  if (result.pose_estimated) {
    nlohmann::json pose;
    pose["description"] = "C_model_frame = scale * rotation * C + translation";
    pose["scale"] = result.pose.scale;
    nlohmann::json rot = nlohmann::json::array();
    for (int r = 0; r < 3; ++r) {
      rot.push_back(
          {result.pose.rotation(r, 0), result.pose.rotation(r, 1), result.pose.rotation(r, 2)});
    }
    pose["rotation"] = rot;
    pose["translation"] = {result.pose.translation[0], result.pose.translation[1],
                           result.pose.translation[2]};
    WriteJsonFile(dir / "pose.json", pose);
  }
}

}  // namespace headfit
