// `headfit model info MODEL`, `headfit model eval MODEL (--params P.json |
// --random SEED | --neutral) -o mesh.obj` and `headfit model landmarks MODEL
// -o landmarks.json`: look inside a head model Xi, evaluate it, bind the
// landmarks to it. MODEL is a model folder, a model.json or a LAD avatar_lad.xml.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <random>

#include "core/error.h"
#include "core/file_util.h"
#include "core/log.h"
#include "models/lad_export.h"
#include "models/lad_model.h"
#include "models/landmarks_io.h"
#include "models/model.h"
#include "pipeline/cli_util.h"
#include "pipeline/commands.h"
#include "pipeline/landmark_binding.h"
#include "pipeline/stage.h"

namespace headfit {
namespace {

// A vertex counts as moved by a parameter when sweeping it to either end
// (the others neutral) moves it by more than this fraction of the head's
// bounding-box diagonal: scale-free, and far above rounding noise.
constexpr double kMovedRelative = 1e-6;

// Alpha from {"params": {name_or_id: alpha01}}; missing ones stay neutral.
Eigen::VectorXd ReadParamsFile(const HeadModel& model, const fs::path& path) {
  const Json json = ReadJsonFile(path);
  if (!json.is_object() || !json.contains("params") || !json["params"].is_object()) {
    throw InputError(path.string() + ": expected {\"params\": {name: value01, ...}}");
  }
  Eigen::VectorXd alpha = model.NeutralAlpha();
  for (const auto& [key, value] : json["params"].items()) {
    const int k = model.FindParam(key);
    if (k < 0) {
      throw InputError(path.string() + ": model " + model.Name() + " has no parameter \"" + key +
                       "\"");
    }
    if (!value.is_number() || !std::isfinite(value.get<double>()) || value.get<double>() < 0 ||
        value.get<double>() > 1) {
      throw InputError(path.string() + ": parameter \"" + key + "\" must be a number in [0, 1]");
    }
    alpha[k] = value.get<double>();
  }
  return alpha;
}

std::string Number(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.6g", value);
  return text;
}

int Info(const HeadModel& model) {
  const Eigen::VectorXd neutral = model.NeutralAlpha();
  const Vertices base = model.Evaluate(neutral);
  const double threshold = kMovedRelative * BoundingBoxSize(base).norm();
  const ModelFrame& frame = model.Frame();
  auto axis = [](const Eigen::Vector3d& a) {
    const char* names = "xyz";
    int i = 0;
    a.cwiseAbs().maxCoeff(&i);
    return std::string(a[i] > 0 ? "+" : "-") + names[i];
  };
  std::cout << "model      " << model.Name() << " (" << model.Kind() << ")\n"
            << "source     " << model.Source().string() << "\n"
            << "vertices   " << model.NumVertices() << "\n"
            << "faces      " << model.GetFaces().rows() << "\n"
            << "units      " << frame.units << " (" << Number(frame.meters_per_unit) << " m), up "
            << axis(frame.up) << ", forward " << axis(frame.forward) << "\n"
            << "landmarks  " << model.Landmarks().bindings.size()
            << (model.Landmarks().bindings.empty()
                    ? " (none: `run` binds them by detection on renders of O; "
                      "`headfit model landmarks` writes them)"
                    : "")
            << "\n"
            << "importance " << (model.Importance().size() ? "per vertex" : "uniform") << "\n"
            << "jacobian   " << (model.HasJacobian() ? "analytic" : "none (black box)") << "\n"
            << "params     " << model.NumParams() << "\n\n";
  std::vector<int> movers(static_cast<size_t>(model.NumVertices()), 0);
  std::printf("%4s  %-28s %-16s %10s %10s %10s %8s %6s %8s\n", "k", "name", "id", "min", "max",
              "neutral", "alpha0", "fitted", "moved");
  Progress progress("model info", model.NumParams());
  for (int k = 0; k < model.NumParams(); ++k) {
    const ParamInfo& p = model.Params()[static_cast<size_t>(k)];
    Eigen::VectorXd displacement = Eigen::VectorXd::Zero(model.NumVertices());
    for (double end : {0.0, 1.0}) {
      Eigen::VectorXd alpha = neutral;
      alpha[k] = end;
      const Vertices v = model.Evaluate(alpha);
      displacement = displacement.cwiseMax((v - base).rowwise().norm());
    }
    int moved = 0;
    for (int i = 0; i < model.NumVertices(); ++i) {
      if (displacement[i] > threshold) {
        ++moved;
        ++movers[static_cast<size_t>(i)];
      }
    }
    std::printf("%4d  %-28s %-16s %10s %10s %10s %8s %6s %8d\n", k, p.name.c_str(), p.id.c_str(),
                Number(p.min).c_str(), Number(p.max).c_str(), Number(p.neutral).c_str(),
                Number(p.NeutralAlpha()).c_str(), p.fitted ? "yes" : "no", moved);
    progress.Step();
  }
  // phi_i = 1 / m_i, m_i = number of parameters that move vertex i.
  std::vector<double> phi;
  int unmoved = 0;
  for (int m : movers) {
    if (m == 0) {
      ++unmoved;
    } else {
      phi.push_back(1.0 / m);
    }
  }
  std::cout << "\nphi = 1/m (m = params moving a vertex by > " << Number(threshold) << " "
            << frame.units << "):\n";
  if (phi.empty()) {
    std::cout << "  no vertex is moved by any parameter\n";
  } else {
    std::sort(phi.begin(), phi.end());
    double sum = 0;
    for (double x : phi) sum += x;
    std::cout << "  vertices moved " << phi.size() << ", unmoved " << unmoved << "\n"
              << "  min " << Number(phi.front()) << "  median " << Number(phi[phi.size() / 2])
              << "  mean " << Number(sum / phi.size()) << "  max " << Number(phi.back())
              << "  (max m = " << static_cast<int>(std::lround(1.0 / phi.front())) << ")\n";
  }
  return 0;
}

}  // namespace

int BindLandmarks(const HeadModel& model, const LandmarksOptions& detector,
                  const LandmarkBindingOptions& options, const fs::path& output,
                  const fs::path& report_path) {
  const LandmarkBindingResult result = BindLandmarksByDetection(model, detector, options);
  WriteLandmarkMap(output, result.map);
  Json report = result.ToJson();
  std::vector<double> spreads;
  int worst = 0;
  for (const auto& l : result.landmarks) {
    if (!l.bound) continue;
    spreads.push_back(l.spread);
    if (l.spread > result.landmarks[worst].spread) worst = l.ibug - 1;
  }
  std::sort(spreads.begin(), spreads.end());
  const double median = spreads.empty() ? 0.0 : spreads[spreads.size() / 2];
  std::printf("bound %zu of 68 landmarks to %s from %zu renders (%zu without a face)%s\n",
              result.map.bindings.size(), model.Name().c_str(), result.views.size(),
              result.views_without_face.size(), result.symmetric ? ", mirror-symmetric" : "");
  std::printf("views agree to %.3f of the outer-eye distance (median over landmarks); "
              "worst iBUG %d: %.3f\n",
              median, worst + 1, result.landmarks[worst].spread);
  // Against the model's own binding, when it has one: how far this
  // detector's notion of each landmark lies from the hand-made map.
  const Mesh head = model.EvaluateMesh(model.NeutralAlpha());
  std::vector<std::optional<Eigen::Vector3d>> own(68);
  for (const auto& b : model.Landmarks().bindings) {
    if (b.ibug_index >= 1 && b.ibug_index <= 68) {
      own[b.ibug_index - 1] = model.Landmarks().Position(b, head.vertices, head.faces);
    }
  }
  std::vector<double> moved(68, -1.0);
  for (const auto& b : result.map.bindings) {
    const auto& o = own[b.ibug_index - 1];
    if (o) {
      moved[b.ibug_index - 1] =
          (result.map.Position(b, head.vertices, head.faces) - *o).norm() / result.eye_distance;
    }
  }
  std::vector<double> inner_moved;
  for (int i = 17; i < 68; ++i) {
    if (moved[i] >= 0) inner_moved.push_back(moved[i]);
  }
  if (!inner_moved.empty()) {
    std::sort(inner_moved.begin(), inner_moved.end());
    const Eigen::VectorXd along_up = head.vertices * model.Frame().up.normalized();
    const double height = along_up.maxCoeff() - along_up.minCoeff();
    const double median_moved = inner_moved[inner_moved.size() / 2];
    std::printf("from the model's own binding: inner landmarks (iBUG 18-68) %.3f of the eye "
                "distance = %.4f of the head height (median)\n",
                median_moved, median_moved * result.eye_distance / height);
    report["own_binding_inner_median_rel_eye_distance"] = median_moved;
    report["own_binding_inner_median_rel_height"] = median_moved * result.eye_distance / height;
  }
  if (!report_path.empty()) WriteJsonFile(report_path, report);
  std::printf("  iBUG  views  spread  from the model's own binding\n");
  for (const auto& l : result.landmarks) {
    if (!l.bound) {
      std::printf("  %4d      -  not bound\n", l.ibug);
      continue;
    }
    const double d = moved[l.ibug - 1];
    std::printf("  %4d  %2d/%-2d  %.3f   %s\n", l.ibug, l.num_views, l.num_detected, l.spread,
                d < 0 ? "-" : (std::to_string(d).substr(0, 5)).c_str());
  }
  LogInfo("wrote " + output.string());
  return 0;
}

int RunModelCommand(const Args& args) {
  CLI::App app(
      "Inspect or evaluate a head model Xi (a model folder, a model.json or a LAD\n"
      "avatar_lad.xml with its mesh files beside it).",
      "model");
  app.require_subcommand(1);
  CommonOptions common;
  AddCommonOptions(app, &common);
  std::string model_path;
  CLI::App* info = app.add_subcommand(
      "info",
      "Parameters (ranges, neutral values, vertices moved), vertex and face counts and "
      "statistics of phi = 1/m.");
  info->add_option("MODEL", model_path, "Model folder, model.json or avatar_lad.xml")->required();
  CLI::App* eval = app.add_subcommand("eval", "Evaluate T(alpha) and write the mesh.");
  eval->add_option("MODEL", model_path, "Model folder, model.json or avatar_lad.xml")->required();
  std::string params_file, output, archetype;
  int seed = 0;
  bool neutral = false;
  auto* params_opt = eval->add_option("--params", params_file,
                                      "JSON {\"params\": {name: alpha01}} (LAD: name or id); "
                                      "missing params are neutral");
  auto* random_opt =
      eval->add_option("--random", seed, "Uniform random alpha for the fitted params (seed)");
  auto* neutral_opt = eval->add_flag("--neutral", neutral, "The neutral head O");
  params_opt->excludes(random_opt)->excludes(neutral_opt);
  random_opt->excludes(neutral_opt);
  eval->add_option("-o,--output", output, "Output mesh (.obj .ply .off .stl)")->required();
  eval->add_option("--lad-archetype", archetype,
                   "LAD only: also write a <linden_genepool> archetype XML");
  CLI::App* bind = app.add_subcommand(
      "landmarks",
      "Bind the 68 iBUG landmarks to the model: render the neutral head from views around\n"
      "the front, detect the landmarks on each, carry them onto the surface, combine.");
  bind->add_option("MODEL", model_path, "Model folder, model.json or avatar_lad.xml")->required();
  std::string bind_output, bind_report;
  bind->add_option("-o,--output", bind_output, "Landmarks file to write (headfit-landmarks/1)")
      ->required();
  bind->add_option("--report", bind_report,
                   "Also write the per-landmark agreement of the views (JSON)");
  std::string bind_overlays;
  bind->add_option("--overlays", bind_overlays,
                   "Also write every render with the detected points into this folder");
  if (auto code = ParseArgs(app, args)) return *code;
  ApplyVerbosity(common);
  const Config config = LoadConfig(common);
  const auto model = LoadModel(model_path, ModelOptionsFromConfig(config));

  if (info->parsed()) return Info(*model);
  if (bind->parsed()) {
    LandmarkBindingOptions options;
    options.overlay_dir = bind_overlays;
    return BindLandmarks(*model, LandmarksOptions::FromConfig(config), options, bind_output,
                         bind_report);
  }

  if (params_opt->count() + random_opt->count() + neutral_opt->count() != 1) {
    throw InputError("headfit model eval: give exactly one of --params, --random, --neutral");
  }
  Eigen::VectorXd alpha = model->NeutralAlpha();
  if (params_opt->count()) {
    alpha = ReadParamsFile(*model, params_file);
  } else if (random_opt->count()) {
    std::mt19937_64 rng(static_cast<uint64_t>(seed));
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int k = 0; k < model->NumParams(); ++k) {
      if (model->Params()[static_cast<size_t>(k)].fitted) alpha[k] = uniform(rng);
    }
  }
  WriteMesh(output, model->EvaluateMesh(alpha));
  if (!archetype.empty()) {
    const auto* lad = dynamic_cast<const LadModel*>(model.get());
    if (!lad) throw InputError("--lad-archetype needs a LAD model, not " + model->Kind());
    WriteLadArchetype(archetype, *lad, alpha, fs::path(output).stem().string());
  }
  Json used = Json::object();
  for (int k = 0; k < model->NumParams(); ++k) used[model->Params()[k].name] = alpha[k];
  LogInfo("wrote " + output + " (" + std::to_string(model->NumVertices()) + " vertices)");
  std::cout << Json{{"params", used}}.dump(2) << "\n";
  return 0;
}

}  // namespace headfit
