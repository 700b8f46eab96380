// `headfit synth`: render synthetic photos of a model with ground truth.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "calibration/landmarks.h"
#include "core/error.h"
#include "core/log.h"
#include "pipeline/cli_util.h"
#include "pipeline/commands.h"
#include "pipeline/stage.h"
#include "render/synth.h"

namespace headfit {
namespace {

// "WxH" -> width, height; throws InputError naming the flag.
void ParseSize(const std::string& text, int* width, int* height) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X')) {
    throw InputError("--size: expected WIDTHxHEIGHT (e.g. 1024x768), got '" + text + "'");
  }
  *width = w;
  *height = h;
}

}  // namespace

namespace {

// iBUG .pts beside each photo from truth.json: every bound landmark at its
// exact projection, occluded ones included (as 300-W annotates them).
void WriteAnnotations(const std::filesystem::path& out_dir) {
  const Json truth = ReadJsonFile(out_dir / "truth.json");
  for (auto it = truth.at("views").begin(); it != truth.at("views").end(); ++it) {
    ImageLandmarks landmarks;
    landmarks.backend = "truth";
    bool complete = true;
    const Json& points = it.value().at("landmarks");
    for (int i = 0; i < kNumLandmarks && i < static_cast<int>(points.size()); ++i) {
      if (!points[i][0].is_number() || !points[i][1].is_number()) {
        complete = false;
        break;
      }
      landmarks.points[i] =
          Landmark2d{Eigen::Vector2d(points[i][0].get<double>(), points[i][1].get<double>()), 1.0};
    }
    if (!complete) {
      LogWarning(it.key() + ": the model does not bind every landmark; no .pts written");
      continue;
    }
    WritePtsFile(out_dir / (std::filesystem::path(it.key()).stem().string() + ".pts"), landmarks);
  }
}

}  // namespace

int RunSynthCommand(const Args& args) {
  CLI::App app(
      "Render synthetic photos of MODEL at known parameters from a camera "
      "rig.\n"
      "Writes PHOTOS_DIR/view_NNN.png, truth.json (parameters, cameras, 68 "
      "landmarks\n"
      "per view), truth.obj (T(alpha*)) and intrinsics.json (read by ingest).\n"
      "The same arguments always give bit-identical files.",
      "synth");
  SynthOptions options;
  std::string model_path, out_dir, params_file, size;
  uint64_t random_seed = 0;
  CommonOptions common;
  bool no_hair = false;
  app.add_option("--model", model_path, "Model folder, model.json or LAD avatar_lad.xml")
      ->required();
  app.add_option("-o,--output", out_dir, "Output folder for the photos (created)")->required();
  auto* params_option = app.add_option(
      "--params", params_file, "JSON {\"params\": {name: value in [0,1]}}; others stay neutral");
  auto* random_option = app.add_option(
      "--random", random_seed, "Draw fitted parameters uniformly in [0.2, 0.8] with this seed");
  params_option->excludes(random_option);
  app.add_option("--views", options.rig.views, "Number of views (ring and dome)")
      ->capture_default_str();
  app.add_option("--size", size, "Image size WIDTHxHEIGHT (default 1024x768)");
  app.add_option("--rig", options.rig.rig,
                 "ring (+-75 deg around the face), dome (rings at -10, 15, 40 deg)\n"
                 "or a JSON file of camera poses")
      ->capture_default_str();
  app.add_option("--focal-mm", options.rig.focal_mm, "Lens focal length in mm")
      ->capture_default_str();
  app.add_option("--sensor-width-mm", options.rig.sensor_width_mm, "Sensor width in mm")
      ->capture_default_str();
  app.add_option("--half-angle", options.rig.ring_half_angle_deg,
                 "Ring azimuth range +-degrees around the face direction")
      ->capture_default_str();
  app.add_option("--elevation", options.rig.ring_elevation_deg, "Ring elevation in degrees")
      ->capture_default_str();
  app.add_option("--fill", options.rig.fill, "Share of the image height the head spans")
      ->capture_default_str();
  app.add_option("--noise", options.render.noise_sigma, "Gaussian pixel noise sigma in 8-bit units")
      ->capture_default_str();
  app.add_option("--seed", options.render.seed, "Seed of the backdrop and pixel noise")
      ->capture_default_str();
  app.add_option("--supersample", options.render.supersample,
                 "Anti-aliasing samples per pixel along each axis")
      ->capture_default_str();
  app.add_option("--ambient", options.render.ambient, "Ambient light level")->capture_default_str();
  app.add_option("--texture-seed", options.appearance.seed, "Seed of the skin and hair pattern")
      ->capture_default_str();
  app.add_option("--freckles", options.appearance.freckles, "Freckle density in [0, 1]")
      ->capture_default_str();
  app.add_flag("--no-hair", no_hair, "Do not paint hair on the scalp");
  bool no_eyeballs = false;
  app.add_flag("--no-eyeballs", no_eyeballs,
               "Do not draw the model's separate eyeball meshes (LAD)");
  std::string texture;
  app.add_option("--texture", texture,
                 "auto (the model's own texture when it has one, i.e. LAD) or "
                 "procedural\n(default: config synth.texture)")
      ->check(CLI::IsMember({"auto", "procedural"}));
  bool annotations = false;
  app.add_flag("--annotations", annotations,
               "Also write iBUG .pts landmark annotations beside each photo "
               "(read by the landmarks stage's `file`/`auto` backends)");
  app.add_option("--threads", options.render.threads, "Rendering threads")->capture_default_str();
  AddCommonOptions(app, &common);
  if (auto code = ParseArgs(app, args)) return *code;
  ApplyVerbosity(common);
  if (!size.empty()) ParseSize(size, &options.rig.width, &options.rig.height);
  options.appearance.hair = !no_hair;
  options.render_parts = !no_eyeballs;

  const Config config = LoadConfig(common);
  AppearanceOptions::Schema().Read(config, &options.appearance);
  if (!texture.empty()) options.appearance.texture = texture;
  options.Check();
  const auto model = LoadModel(model_path, ModelOptionsFromConfig(config));
  Eigen::VectorXd alpha = model->NeutralAlpha();
  if (!params_file.empty()) {
    alpha = ReadParamsFile(params_file, *model);
  } else if (random_option->count() > 0) {
    alpha = RandomAlpha(*model, random_seed, options.random_lo, options.random_hi);
  }
  SynthesizePhotos(*model, model_path, alpha, options, out_dir);
  if (annotations) WriteAnnotations(out_dir);
  std::cout << (std::filesystem::path(out_dir) / "truth.json").string() << "\n";
  return 0;
}

}  // namespace headfit
