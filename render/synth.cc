#include "render/synth.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include "core/error.h"
#include "core/log.h"
#include "render/noise.h"

namespace headfit {

void SynthOptions::Check() const {
  rig.Check();
  render.Check();
  appearance.Check();
  if (!(random_lo >= 0.0 && random_hi <= 1.0 && random_lo <= random_hi)) {
    throw InputError("option 'synth.random_range': need 0 <= lo <= hi <= 1");
  }
  if (!(visibility_tolerance > 0.0 && visibility_tolerance < 0.5)) {
    throw InputError("option 'synth.visibility_tolerance': must be in (0, 0.5)");
  }
}

Eigen::VectorXd ReadParamsFile(const std::filesystem::path& path, const HeadModel& model) {
  const Json json = ReadJsonFile(path);
  if (!json.is_object() || !json.contains("params") || !json["params"].is_object()) {
    throw InputError(path.string() + ": expected {\"params\": {name: value in [0, 1]}}");
  }
  Eigen::VectorXd alpha = model.NeutralAlpha();
  for (const auto& [name, value] : json["params"].items()) {
    const int k = model.FindParam(name);
    if (k < 0) {
      throw InputError(path.string() + ": model " + model.Name() + " has no parameter '" + name +
                       "'");
    }
    if (!value.is_number() || !(value.get<double>() >= 0.0 && value.get<double>() <= 1.0)) {
      throw InputError(path.string() + ": parameter '" + name + "' must be a number in [0, 1]");
    }
    alpha[k] = value.get<double>();
  }
  return alpha;
}

Eigen::VectorXd RandomAlpha(const HeadModel& model, uint64_t seed, double lo, double hi) {
  Eigen::VectorXd alpha = model.NeutralAlpha();
  Random random(HashCombine(seed, 0x616c706861ULL));
  for (int k = 0; k < model.NumParams(); ++k) {
    // Draw for every parameter so that a parameter's value does not depend
    // on whether an earlier one is fitted.
    const double value = random.Uniform(lo, hi);
    if (model.Params()[k].fitted) alpha[k] = value;
  }
  return alpha;
}

std::vector<ProjectedLandmark> ProjectLandmarks(const LandmarkMap& landmarks,
                                                const Vertices& vertices, const Faces& faces,
                                                const PinholeCamera& camera,
                                                const RasterBuffers& buffers,
                                                double visibility_tolerance) {
  std::vector<ProjectedLandmark> result(68);
  for (int i = 0; i < 68; ++i) result[i].ibug_index = i + 1;
  for (const LandmarkBinding& binding : landmarks.bindings) {
    if (binding.ibug_index < 1 || binding.ibug_index > 68) continue;
    ProjectedLandmark& out = result[binding.ibug_index - 1];
    const Eigen::Vector3d p = camera.ToCamera(landmarks.Position(binding, vertices, faces));
    out.bound = true;
    out.depth = p.z();
    if (!(p.z() > 0.0)) continue;
    out.pixel = camera.ProjectCamera(p);
    const int x = static_cast<int>(std::lround(out.pixel.x()));
    const int y = static_cast<int>(std::lround(out.pixel.y()));
    if (x < 0 || y < 0 || x >= buffers.width || y >= buffers.height) continue;
    out.visible = buffers.DepthAt(x, y) >= p.z() * (1.0 - visibility_tolerance);
  }
  return result;
}

void SynthesizePhotos(const HeadModel& model, const std::string& model_reference,
                      const Eigen::VectorXd& alpha, const SynthOptions& options,
                      const std::filesystem::path& out_dir) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const Mesh mesh = model.EvaluateMesh(alpha);
  const HeadAppearance appearance(model, options.appearance);
  LogInfo(appearance.textured()
              ? "synth: skin from the model's texture (" + appearance.texture()->description +
                    ", base " + options.appearance.texture_base + ")"
              : std::string("synth: procedural skin"));
  // Render-only parts (LAD's eyeballs): drawn and occluding, not in the
  // truth mesh. The rig frames the head alone, as before.
  const std::vector<RenderPart> parts =
      options.render_parts ? model.RenderParts(alpha) : std::vector<RenderPart>{};
  for (const RenderPart& part : parts) {
    LogInfo("synth: drawing " + part.name + " (" + std::to_string(part.vertices.rows()) +
            " vertices, " + std::to_string(part.faces.rows()) + " faces)");
  }
  const std::vector<RigView> views = MakeRig(options.rig, mesh.vertices, model.Frame());
  std::filesystem::create_directories(out_dir);

  // Remove photos of an earlier run that this run will not overwrite, so
  // the folder never mixes two rigs.
  std::set<std::string> names;
  for (const RigView& view : views) {
    if (!names.insert(view.name).second) {
      throw InputError("synth: two cameras are both named " + view.name);
    }
  }
  for (const auto& entry : std::filesystem::directory_iterator(out_dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("view_", 0) == 0 && entry.path().extension() == ".png" &&
        names.count(name) == 0) {
      std::filesystem::remove(entry.path());
    }
  }

  Json truth_views = Json::object();
  Json intrinsics = Json::object();
  Progress progress("synth: rendering", static_cast<int>(views.size()));
  int index = 0;
  int visible_total = 0;
  for (const RigView& view : views) {
    const RenderResult render = RenderHead(view.camera, mesh.vertices, mesh.faces, appearance,
                                           model.Frame(), options.render, index++, parts);
    WritePng(out_dir / view.name, render.image);
    const auto landmarks =
        ProjectLandmarks(model.Landmarks(), mesh.vertices, mesh.faces, view.camera, render.buffers,
                         options.visibility_tolerance);
    Json list = Json::array();
    for (const ProjectedLandmark& lm : landmarks) {
      if (!lm.bound || !(lm.depth > 0.0)) {
        list.push_back({nullptr, nullptr, 0});
      } else {
        list.push_back({lm.pixel.x(), lm.pixel.y(), lm.visible ? 1 : 0});
        visible_total += lm.visible ? 1 : 0;
      }
    }
    const PinholeCamera& c = view.camera;
    truth_views[view.name] = {{"fx", c.fx},
                              {"fy", c.fy},
                              {"cx", c.cx},
                              {"cy", c.cy},
                              {"camera_from_world", MatrixToJson(c.camera_from_world)},
                              {"landmarks", list}};
    intrinsics[view.name] = {{"fx", c.fx},
                             {"fy", c.fy},
                             {"cx", c.cx},
                             {"cy", c.cy},
                             {"focal_mm", c.fx / c.width * options.rig.sensor_width_mm},
                             {"sensor_width_mm", options.rig.sensor_width_mm}};
    progress.Step();
  }

  Json params = Json::object(), raw = Json::object();
  for (int k = 0; k < model.NumParams(); ++k) {
    const ParamInfo& info = model.Params()[k];
    params[info.name] = alpha[k];
    raw[info.name] = info.ToRaw(alpha[k]);
  }
  WriteMesh(out_dir / "truth.obj", mesh);
  // Also the model relative to the photos, so eval finds it from any
  // working directory when the folders move together.
  Json model_from_truth = nullptr;
  std::error_code ec;
  if (std::filesystem::exists(model_reference, ec)) {
    model_from_truth =
        std::filesystem::absolute(model_reference)
            .lexically_normal()
            .lexically_relative(std::filesystem::absolute(out_dir).lexically_normal())
            .generic_string();
  }
  Json truth = {{"format", "headfit-truth/1"},
                {"model", model_reference},
                {"model_from_truth_dir", model_from_truth},
                {"model_kind", model.Kind()},
                {"model_name", model.Name()},
                {"params", params},
                {"raw_values", raw},
                {"mesh", "truth.obj"},
                {"image_size", {options.rig.width, options.rig.height}},
                {"pixel_convention", "0-based, pixel centres at integer coordinates"},
                {"views", truth_views}};
  WriteJsonFile(out_dir / "intrinsics.json",
                {{"format", "headfit-intrinsics/1"},
                 {"pixel_convention", "0-based, pixel centres at integer coordinates"},
                 {"images", intrinsics}});
  WriteJsonFile(out_dir / "truth.json", truth);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  LogInfo("synth: wrote " + std::to_string(views.size()) + " views (" +
          std::to_string(visible_total) + " visible landmarks) to " + out_dir.string() + " in " +
          std::to_string(seconds) + " s");
}

}  // namespace headfit
