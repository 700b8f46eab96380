#include "fitting/fit_outputs.h"

#include <algorithm>

#include "core/file_util.h"
#include "core/mesh.h"
#include "models/lad_export.h"
#include "models/lad_model.h"

namespace headfit {

nlohmann::json FitParamsJson(const HeadModel& model, const FitResult& result) {
  nlohmann::json j;
  j["model"] = model.Name();
  nlohmann::json params = nlohmann::json::object();
  nlohmann::json raw = nlohmann::json::object();
  nlohmann::json ident = nlohmann::json::object();
  const auto& infos = model.Params();
  for (size_t k = 0; k < infos.size(); ++k) {
    params[infos[k].name] = result.alpha[static_cast<Eigen::Index>(k)];
    raw[infos[k].name] = infos[k].ToRaw(result.alpha[static_cast<Eigen::Index>(k)]);
    if (k < result.identifiability.size())
      ident[infos[k].name] = result.identifiability[k].ToJson();
  }
  j["params"] = params;
  j["raw_values"] = raw;
  j["loss"] = result.loss;
  j["solver"] = result.solver;
  j["iterations"] = result.iterations;
  j["model_evaluations"] = result.model_evaluations;
  j["time_ms"] = result.time_ms;
  j["identifiability"] = ident;
  return j;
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
  nlohmann::json params = FitParamsJson(model, result);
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
