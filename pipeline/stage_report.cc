// report: WORK_DIR/report/index.html, self-contained (only relative links to
// PNGs beside it, no scripts, no network), showing every stage:
//   - each photo with its detected (green) and reprojected (red) landmarks,
//   - the fitted model T(alpha) drawn over each photo,
//   - the fit residual ||C_i - T_i|| as a heat map from several angles (C:
//     the refinement's mesh when it ran),
//   - the parameters as a bar chart with their identifiability flags, and
//     the refinement's rounds or why it did not run,
//   - the time of each stage.
// Sections whose stage has not run say so instead of being left out.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "calibration/reconstruct_files.h"
#include "core/error.h"
#include "core/log.h"
#include "core/markup.h"
#include "core/mesh.h"
#include "core/parallel.h"
#include "pipeline/calibrate_files.h"
#include "pipeline/quality.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"
#include "render/camera.h"
#include "render/image_codec.h"
#include "render/rasterizer.h"

namespace headfit {
namespace {

struct ReportOptions {
  // Width in pixels of the report's images (photos are scaled to it).
  int image_width = 800;
  // Number of views around the head for the residual heat maps.
  int heatmap_views = 4;
  // Residual (model units) shown as full red; 0 = the 95th percentile.
  double heatmap_max = 0.0;

  static const OptionSchema<ReportOptions>& Schema() {
    using O = ReportOptions;
    static const OptionSchema<O> schema =
        OptionSchema<O>("report")
            .Number("image_width", &O::image_width, Range::Closed(64, 4096),
                    "Width in pixels of the report's images (photos are scaled down to it).")
            .Number("heatmap_views", &O::heatmap_views, Range::Closed(1, 12),
                    "Views around the head for the residual heat maps.")
            .Number("heatmap_max", &O::heatmap_max, Range::AtLeast(0),
                    "Residual (model units) drawn as full red; 0 = the 95th percentile.");
    return schema;
  }
  static ReportOptions FromConfig(const Config& config) {
    return ReadOptions<ReportOptions>(config);
  }
  void Check() const { Schema().CheckValues(*this); }
};

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

// One line on the fit's refinement (fit/refine.json): how many rounds ran and
// how far the last one still moved T(alpha), or why none ran.
std::string RefinementHtml(const Json& refine) {
  if (refine.is_null() || !refine.contains("rounds") || !refine["rounds"].is_array()) return "";
  const Json skipped = refine.value("skipped", Json());
  if (skipped.is_string()) {
    return "<p>Refinement not run: " + EscapeMarkup(skipped.get<std::string>()) + ".</p>\n";
  }
  const Json& rounds = refine["rounds"];
  if (rounds.size() < 2) return "";
  const Json& last = rounds.back();
  const size_t count = rounds.size() - 1;
  return "<p>Refinement: " + std::to_string(count) + (count == 1 ? " round" : " rounds") +
         " of calibrate's registration from T(&alpha;) and a refit (fit/refine.json); "
         "the last changed a parameter by at most " +
         Format("%.3g", last.value("largest_parameter_change", 0.0)) + " and moved T(&alpha;) by " +
         Format("%.3g", 100.0 * last.value("fitted_rms_change_rel_height", 0.0)) +
         " % of the head height (RMS).</p>\n";
}

// One line on the cameras (reconstruct/cameras.json): how they were found,
// how many photos registered, and whether the landmarks pinned them.
std::string CamerasHtml(const std::optional<CamerasFile>& cameras) {
  if (!cameras) return "";
  const bool known_rig = cameras->mode == "known-rig";
  std::string html = std::string("<p>Cameras: ") +
                     (known_rig ? "the given rig's poses" : "COLMAP's structure from motion") +
                     ", " + std::to_string(cameras->num_registered) + " of " +
                     std::to_string(cameras->num_images) + " photos registered, " +
                     std::to_string(cameras->num_points) + " points, mean reprojection error " +
                     Format("%.2f", cameras->mean_reprojection_error) + " px";
  const Json& sharing = cameras->camera_sharing;
  if (!known_rig && sharing.is_object() && sharing.contains("single_camera")) {
    html += std::string("; ") +
            (sharing.value("single_camera", true) ? "one shared camera" : "one camera per photo");
    if (sharing.value("reason", Json()).is_string()) {
      html += " (" + EscapeMarkup(sharing["reason"].get<std::string>()) + ")";
    }
  }
  const Json& tracks = cameras->landmark_tracks;
  if (tracks.is_object() && tracks.value("used", false)) {
    html += "; the landmarks were tracks of it (median reprojection error " +
            Format("%.2f", tracks.value("median_error_px", 0.0)) + " px)";
  } else if (tracks.is_object() && tracks.value("skipped", Json()).is_string()) {
    html += "; the landmarks were not used as tracks: " +
            EscapeMarkup(tracks["skipped"].get<std::string>());
    if (tracks.value("median_error_px", Json()).is_number()) {
      html += " (median " + Format("%.2f", tracks["median_error_px"].get<double>()) +
              " px, at most " + Format("%.2f", tracks.value("max_error_px", 0.0)) + ")";
    }
  }
  return html + ".</p>\n";
}

// The quality figures (pipeline/quality.h): the verdict and a row per view.
std::string QualityHtml(const Json& quality) {
  const auto cell = [](const Json& value, const char* format) {
    return value.is_number() ? Format(format, value.get<double>()) : std::string("&ndash;");
  };
  std::string html =
      "<h2>Quality without ground truth</h2>\n<p><b>" +
      EscapeMarkup(quality.value("verdict_line", std::string("unknown"))) +
      "</b>. The fitted model's landmarks against each photo's (inner points iBUG 18&ndash;68 "
      "and the jaw's outline apart; as a fraction of the photo's outer-eye distance too), "
      "and its silhouette against the photo's head mask.</p>\n<table><tr><th>view</th>"
      "<th>landmarks</th><th>inner px (median / max)</th><th>inner / eye distance</th>"
      "<th>jaw px (median / max)</th><th>silhouette IoU</th><th>hidden points</th></tr>\n";
  for (const Json& view : quality.value("views", Json::array())) {
    html += "<tr><td>" + EscapeMarkup(view.value("name", "")) + "</td><td>" +
            EscapeMarkup(view.value("backend", "")) + " " + EscapeMarkup(view.value("detector", "")) +
            "</td><td>" + cell(view["inner_median_px"], "%.1f") + " / " +
            cell(view["inner_max_px"], "%.1f") + "</td><td>" +
            cell(view.value("inner_median_rel", Json()), "%.3f") + "</td><td>" +
            cell(view["jaw_median_px"], "%.1f") + " / " + cell(view["jaw_max_px"], "%.1f") +
            "</td><td>" + cell(view["silhouette_iou"], "%.2f") + "</td><td>" +
            std::to_string(view.value("hidden", 0)) + "</td></tr>\n";
  }
  return html + "</table>\n";
}

// Optional JSON output of a stage: null when the stage did not complete.
Json StageJson(const fs::path& work_dir, const std::string& stage, const std::string& file,
               StageContext* context) {
  const fs::path manifest = work_dir / stage / "manifest.json";
  const fs::path path = work_dir / stage / file;
  if (!fs::exists(manifest) || !fs::exists(path)) return nullptr;
  try {
    if (ReadJsonFile(manifest).value("status", "") != "done") return nullptr;
    context->AddInput(path);
    return ReadJsonFile(path);
  } catch (const InputError& e) {
    LogWarning(e.what());
    return nullptr;
  }
}

// A typed file of a completed stage (`read`: its reader), or nullopt with a
// warning when the stage has not completed or the file is unreadable: the
// report shows what there is.
template <typename Reader>
auto StageFile(const fs::path& work_dir, const std::string& stage, const std::string& file,
               StageContext* context, Reader read, const std::string& consequence = "")
    -> std::optional<decltype(read(fs::path()))> {
  const fs::path manifest = work_dir / stage / "manifest.json";
  const fs::path path = work_dir / stage / file;
  if (!fs::exists(manifest) || !fs::exists(path)) return std::nullopt;
  try {
    if (ReadJsonFile(manifest).value("status", "") != "done") return std::nullopt;
    context->AddInput(path);
    return read(path);
  } catch (const InputError& e) {
    LogWarning(e.what() + consequence);
    return std::nullopt;
  }
}

// Shades a mesh seen by `camera` into `canvas` (BGR), blending `opacity`;
// per-vertex colours (RGB 0..255) or a neutral grey when empty.
void DrawShadedMesh(const PinholeCamera& camera, const Vertices& world, const Faces& faces,
                    const Eigen::Matrix<double, Eigen::Dynamic, 3>& colors, double opacity,
                    cv::Mat* canvas) {
  RasterOptions raster;
  const RasterBuffers buffers = Rasterize(camera, world, faces, raster);
  const Vertices normals = VertexNormals(world, faces);
  const Eigen::Vector3d eye = camera.Center();
  for (int y = 0; y < buffers.height; ++y) {
    for (int x = 0; x < buffers.width; ++x) {
      if (!buffers.Covered(x, y)) continue;
      const Eigen::Vector3d p = InterpolateAt(buffers, faces, world, x, y);
      Eigen::Vector3d n = InterpolateAt(buffers, faces, normals, x, y).normalized();
      const Eigen::Vector3d to_eye = (eye - p).normalized();
      const double lambert = std::abs(n.dot(to_eye));  // headlight
      const double shade = 0.25 + 0.75 * lambert;
      Eigen::Vector3d rgb(200, 190, 180);
      if (colors.rows() == world.rows()) rgb = InterpolateAt(buffers, faces, colors, x, y);
      cv::Vec3b& pixel = canvas->at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) {
        const double value = std::clamp(rgb[2 - c] * shade, 0.0, 255.0);
        pixel[c] = static_cast<uint8_t>(std::lround((1 - opacity) * pixel[c] + opacity * value));
      }
    }
  }
}

PinholeCamera Scaled(const PinholeCamera& camera, double s) {
  PinholeCamera scaled = camera;
  scaled.width = static_cast<int>(std::lround(camera.width * s));
  scaled.height = static_cast<int>(std::lround(camera.height * s));
  scaled.fx *= s;
  scaled.fy *= s;
  scaled.cx = (camera.cx + 0.5) * s - 0.5;
  scaled.cy = (camera.cy + 0.5) * s - 0.5;
  return scaled;
}

// One line on how the uncertainties were measured (fit/uncertainty.json).
std::string UncertaintyHtml(const Json& uncertainty) {
  if (!uncertainty.is_object()) return "";
  if (uncertainty.contains("skipped") && uncertainty["skipped"].is_string()) {
    return "<p>Error bars: &#177;2 of the residual-based uncertainty alone (" +
           EscapeMarkup(uncertainty["skipped"].get<std::string>()) +
           "); it misses what C gets wrong inside the model's span.</p>\n";
  }
  const int faces = static_cast<int>(uncertainty.value("faces", Json::array()).size());
  const int gross = uncertainty.value("gross_failures", 0);
  std::string line = "<p>Error bars: &#177;2 uncertainties, measured by running calibrate and the "
                     "fit again on the photo data moved as if the head were " +
                     std::to_string(faces) + " other faces near this one (fit/uncertainty.json)";
  if (gross > 0) {
    line += "; " + std::to_string(gross) +
            " of them came out wrong in most parameters, a sign that calibrate may fail on "
            "faces like this one";
  }
  return line + ".</p>\n";
}

std::string SvgBarChart(const Json& params) {
  const Json& values = params["params"];
  const Json identifiability = params.value("identifiability", Json::object());
  const int rows = static_cast<int>(values.size());
  const int row_h = 18, label_w = 260, bar_w = 360, width = label_w + bar_w + 340;
  std::ostringstream svg;
  svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << width << "' height='"
      << rows * row_h + 30 << "' font-family='sans-serif' font-size='12'>";
  svg << "<text x='" << label_w << "' y='12'>0</text><text x='" << label_w + bar_w - 8
      << "' y='12'>1</text>";
  int row = 0;
  for (auto it = values.begin(); it != values.end(); ++it, ++row) {
    const double v = it.value().is_number() ? it.value().get<double>() : 0.0;
    const int y = 18 + row * row_h;
    std::string flags;
    std::optional<double> uncertainty;
    if (identifiability.contains(it.key())) {
      const Json& info = identifiability[it.key()];
      if (info.contains("flags") && info["flags"].is_array()) {
        for (const Json& flag : info["flags"]) {
          if (flag.is_string()) flags += (flags.empty() ? "" : ", ") + flag.get<std::string>();
        }
      }
      if (info.contains("uncertainty") && info["uncertainty"].is_number() &&
          flags.find("not_fitted") == std::string::npos) {
        uncertainty = info["uncertainty"].get<double>();
      }
      // A parameter whose change the method follows only in part (the
      // resampled faces' response): the photos do not show all of it.
      if (info.contains("response") && info["response"].is_number() &&
          info["response"].get<double>() < 0.8) {
        flags += (flags.empty() ? "" : ", ") +
                 Format("follows %.0f %% of a change", 100.0 * info["response"].get<double>());
      }
    }
    const bool flagged = !flags.empty();
    svg << "<text x='" << label_w - 6 << "' y='" << y + 12 << "' text-anchor='end'>"
        << EscapeMarkup(it.key()) << "</text>";
    svg << "<rect x='" << label_w << "' y='" << y + 2 << "' width='" << bar_w << "' height='"
        << row_h - 5 << "' fill='#eee'/>";
    svg << "<rect x='" << label_w << "' y='" << y + 2 << "' width='"
        << std::lround(std::clamp(v, 0.0, 1.0) * bar_w) << "' height='" << row_h - 5 << "' fill='"
        << (flagged ? "#d08c2c" : "#3b7dd8") << "'/>";
    // The error bar spans +-2 uncertainties: where the truth lies for about
    // 19 faces in 20 (fit/uncertainty.json).
    if (uncertainty) {
      const auto x_of = [&](double a) {
        return label_w + std::lround(std::clamp(a, 0.0, 1.0) * bar_w);
      };
      const long lo = x_of(v - 2.0 * *uncertainty), hi = x_of(v + 2.0 * *uncertainty);
      const int mid = y + 2 + (row_h - 5) / 2;
      svg << "<path d='M" << lo << " " << mid << "H" << hi << "M" << lo << " " << mid - 4 << "V"
          << mid + 4 << "M" << hi << " " << mid - 4 << "V" << mid + 4
          << "' stroke='#222' stroke-width='1.5' fill='none'/>";
    }
    svg << "<text x='" << label_w + bar_w + 6 << "' y='" << y + 12 << "'>" << Format("%.3f", v)
        << (uncertainty ? Format(" &#177; %.3f", *uncertainty) : std::string())
        << (flagged ? "  [" + EscapeMarkup(flags) + "]" : "") << "</text>";
  }
  svg << "</svg>";
  return svg.str();
}

}  // namespace

void CheckReportOptions(const Config& config) { ReportOptions::FromConfig(config); }
const OptionList& ReportOptionSchema() { return ReportOptions::Schema(); }

void RunReportStage(StageContext& context) {
  const ReportOptions options = ReportOptions::FromConfig(*context.config);
  const fs::path& out = context.stage_dir;
  // The pictures are all drawn again; none of an earlier run (a photo since
  // removed, the PNG overlays of older versions) may stay in the folder.
  for (const auto& entry : fs::directory_iterator(out)) {
    const std::string ext = entry.path().extension().string();
    if (entry.is_regular_file() && (ext == ".png" || ext == ".jpg")) fs::remove(entry.path());
  }
  const Json images = StageJson(context.work_dir, "ingest", "images.json", &context);
  const Json landmarks = StageJson(context.work_dir, "landmarks", "landmarks.json", &context);
  const std::optional<CamerasFile> cameras =
      StageFile(context.work_dir, "reconstruct", "cameras.json", &context, ReadCamerasFile);
  const std::optional<Landmarks3dFile> landmarks3d =
      StageFile(context.work_dir, "reconstruct", "landmarks3d.json", &context, ReadLandmarks3dFile);
  // The landmarks as calibrate used them, after the geometry's guidance.
  const Json used_landmarks = StageJson(context.work_dir, "reconstruct", "landmarks.json", &context);
  const std::optional<AlignmentFile> alignment =
      StageFile(context.work_dir, "calibrate", "alignment.json", &context, ReadAlignmentFile,
                "; the fitted model is left out of the photos");
  const Json params = StageJson(context.work_dir, "fit", "params.json", &context);
  std::optional<Mesh> fitted, calibrated;
  if (!params.is_null() && fs::exists(context.work_dir / "fit" / "fitted.obj")) {
    fitted = ReadMesh(context.work_dir / "fit" / "fitted.obj");
    context.AddInput(context.work_dir / "fit" / "fitted.obj");
  }
  // The mesh the final fit was made to: the refinement's, when it ran.
  const fs::path fitted_to = fs::exists(context.work_dir / "fit" / "refined.obj")
                                 ? context.work_dir / "fit" / "refined.obj"
                                 : context.work_dir / "calibrate" / "calibrated.obj";
  if (alignment && fs::exists(fitted_to)) {
    calibrated = ReadMesh(fitted_to);
    context.AddInput(fitted_to);
  }
  const std::optional<Eigen::Matrix4d> world_from_model =
      alignment ? std::optional<Eigen::Matrix4d>(alignment->world_from_model.Matrix())
                : std::nullopt;
  // T(alpha) where the photos see the head (pipeline/quality.h).
  std::optional<Vertices> fitted_world;
  const fs::path c_path = context.work_dir / "calibrate" / "calibrated.obj";
  if (fitted && world_from_model && fs::exists(c_path)) {
    fitted_world = PlaceFittedInPhotos(*fitted, ReadMesh(c_path), *world_from_model);
    context.AddInput(c_path);
  }

  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>headfit report</title>"
          "<style>body{font-family:sans-serif;margin:2em;max-width:1400px}"
          "img{max-width:100%;border:1px solid #ccc}figure{display:inline-block;margin:6px;"
          "vertical-align:top}figcaption{font-size:12px;color:#555}"
          "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
          ".missing{color:#a33}</style></head><body>\n";
  html << "<h1>headfit report</h1>\n<p>Workspace <code>" << EscapeMarkup(context.work_dir.string())
       << "</code>, photos <code>" << EscapeMarkup(context.photos_dir.string())
       << "</code>, model <code>" << EscapeMarkup(context.model_path.string()) << "</code>.</p>\n";

  // Timings.
  html << "<h2>Stages</h2>\n<table><tr><th>stage</th><th>status</th><th>time (s)</th></tr>\n";
  for (const std::string& stage : StageNames()) {
    if (stage == "report") continue;
    const fs::path manifest_path = context.work_dir / stage / "manifest.json";
    std::string status = "not run";
    std::string seconds = "";
    if (fs::exists(manifest_path)) {
      try {
        const Json manifest = ReadJsonFile(manifest_path);
        status = manifest.value("status", "?");
        seconds = Format("%.2f", manifest.value("duration_s", 0.0));
      } catch (const InputError&) {
        status = "unreadable manifest";
      }
    }
    html << "<tr><td>" << stage << "</td><td>" << EscapeMarkup(status) << "</td><td>" << seconds
         << "</td></tr>\n";
  }
  html << "</table>\n" << CamerasHtml(cameras);

  // How well the fit explains the photos, without ground truth.
  Json quality;
  if (fitted && world_from_model && cameras && !landmarks.is_null()) {
    try {
      quality = EvaluateWithoutTruth(context.work_dir, context.Model());
    } catch (const std::runtime_error& e) {  // StageError, InputError
      LogWarning(std::string("report: no quality figures: ") + e.what());
    }
  }
  if (quality.is_null()) {
    fs::remove(out / "quality.json");  // none of an earlier run may stand for this one
  } else {
    WriteJsonFile(out / "quality.json", quality);
    html << QualityHtml(quality);
    context.summary["quality"] = quality["verdict_line"];
  }

  // Parameters.
  html << "<h2>Parameters</h2>\n";
  if (params.is_null() || !params.contains("params")) {
    html << "<p class='missing'>The fit stage has not completed.</p>\n";
  } else {
    html << "<p>Solver " << EscapeMarkup(params.value("solver", "?")) << ", loss "
         << Format("%.6g", params.value("loss", 0.0)) << ", " << params.value("iterations", 0)
         << " iterations, " << params.value("model_evaluations", 0)
         << " model evaluations. Orange bars are "
         << "flagged as poorly determined by the data.</p>\n"
         << UncertaintyHtml(StageJson(context.work_dir, "fit", "uncertainty.json", &context))
         << SvgBarChart(params) << "\n"
         << RefinementHtml(StageJson(context.work_dir, "fit", "refine.json", &context));
  }

  // Residual heat maps, in the model frame, from several angles.
  html << "<h2>Fit residuals ||C<sub>i</sub> &minus; T<sub>i</sub>(&alpha;)||</h2>\n";
  if (fitted_to.filename() == "refined.obj") {
    html << "<p>C<sub>i</sub>: the refinement's mesh (fit/refined.obj), which the final fit was "
            "made to.</p>\n";
  }
  if (!fitted || !calibrated || fitted->num_vertices() != calibrated->num_vertices()) {
    html << "<p class='missing'>Needs calibrate and fit outputs.</p>\n";
  } else {
    const Eigen::VectorXd residual = (calibrated->vertices - fitted->vertices).rowwise().norm();
    std::vector<double> sorted(residual.data(), residual.data() + residual.size());
    std::sort(sorted.begin(), sorted.end());
    const double hi =
        options.heatmap_max > 0
            ? options.heatmap_max
            : std::max(sorted[static_cast<size_t>(0.95 * (sorted.size() - 1))], 1e-12);
    Eigen::Matrix<double, Eigen::Dynamic, 3> colors(residual.size(), 3);
    for (Eigen::Index i = 0; i < residual.size(); ++i) {
      colors.row(i) = HeatmapColor(residual[i], 0.0, hi).cast<double>();
    }
    const ModelFrame& frame = context.Model().Frame();
    const Eigen::Vector3d up = frame.up.normalized();
    const Eigen::Vector3d forward = frame.forward.normalized();
    const Eigen::Vector3d centre = fitted->vertices.colwise().mean().transpose();
    const double radius = BoundingBoxSize(fitted->vertices).norm() * 0.5;
    const int size = std::min(options.image_width, 480);
    for (int k = 0; k < options.heatmap_views; ++k) {
      const double angle = 2.0 * M_PI * k / options.heatmap_views;
      const Eigen::Vector3d direction = (Eigen::AngleAxisd(angle, up) * forward).normalized();
      PinholeCamera camera;
      camera.width = camera.height = size;
      camera.fx = camera.fy = size * 1.4;
      camera.cx = camera.cy = (size - 1) / 2.0;
      camera.camera_from_world = LookAt(centre + direction * radius * 3.2, centre, up);
      cv::Mat canvas(size, size, CV_8UC3, cv::Scalar(255, 255, 255));
      DrawShadedMesh(camera, fitted->vertices, fitted->faces, colors, 1.0, &canvas);
      const std::string name = "residual_" + std::to_string(k) + ".png";
      WriteImageAtomic(out / name, canvas);
      html << "<figure><img src='" << name << "' alt='residual view " << k << "'><figcaption>"
           << Format("%.0f", angle * 180 / M_PI) << "&deg; from the front</figcaption></figure>\n";
    }
    html << "<p>Blue 0, red &ge; " << Format("%.4g", hi) << " " << EscapeMarkup(frame.units)
         << "; median " << Format("%.4g", sorted[sorted.size() / 2]) << ", max "
         << Format("%.4g", sorted.back()) << ".</p>\n";
  }

  // Photos with landmarks and the fitted model.
  html << "<h2>Photos</h2>\n";
  if (images.is_null()) {
    html << "<p class='missing'>The ingest stage has not completed.</p>\n";
  } else {
    html << "<p>Green: the landmarks used (after the geometry's guidance). Orange: detected "
            "but not used (no support from the other views, or hidden). Red: 3D landmarks "
            "reprojected. Right: the fitted model drawn over the photo.</p>\n";
    // Each photo's pictures are independent (reading, drawing, PNG encoding
    // are most of this stage's time): made in parallel, the page in order.
    const Json& records = images["images"];
    const int num_photos = static_cast<int>(records.size());
    std::vector<std::string> figures(num_photos);
    std::vector<char> was_read(num_photos, 0);
    Progress progress("report", num_photos);
    std::mutex progress_mutex;
    ParallelFor(num_photos, 0, [&](int i) {
      const Json& record = records[i];
      const std::string name = record.value("name", "");
      const fs::path path = record.value("path", "");
      cv::Mat photo;
      try {
        photo = ReadBgrImage(path);
      } catch (const InputError&) {
        // Left out of the report (was_read stays 0).
      }
      {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress.Step();
      }
      if (photo.empty()) return;
      was_read[i] = 1;
      std::ostringstream figure;
      const double scale = std::min(1.0, double(options.image_width) / photo.cols / 2.0 * 2.0);
      cv::Mat small;
      cv::resize(photo, small, cv::Size(), scale, scale, cv::INTER_AREA);
      cv::Mat marked = small.clone();
      const int radius = std::max(2, small.cols / 250);
      // The detector's points (orange where unused), then the used ones over them.
      const bool have_used = !used_landmarks.is_null() && used_landmarks.contains("images");
      for (const Json* source : {&landmarks, &used_landmarks}) {
        const bool used = source == &used_landmarks || !have_used;
        if (source->is_null() || !(*source).contains("images") ||
            !(*source)["images"].contains(name)) {
          continue;
        }
        const Json& points = (*source)["images"][name]["landmarks"];
        if (!points.is_array()) continue;
        for (const Json& p : points) {
          if (!p.is_array() || p.size() < 2) continue;
          cv::circle(marked, cv::Point2d(p[0].get<double>() * scale, p[1].get<double>() * scale),
                     radius, used ? cv::Scalar(40, 200, 40) : cv::Scalar(0, 150, 255), cv::FILLED,
                     cv::LINE_AA);
        }
      }
      std::optional<PinholeCamera> camera;
      const CameraEntry* entry = nullptr;
      if (cameras && cameras->images.count(name)) entry = &cameras->images.at(name);
      if (entry && entry->registered) {
        PinholeCamera full;
        full.fx = entry->fx;
        full.fy = entry->fy;
        full.cx = entry->cx;
        full.cy = entry->cy;
        full.camera_from_world = entry->camera_from_world;
        full.width = photo.cols;
        full.height = photo.rows;
        camera = Scaled(full, scale);
      }
      if (camera && landmarks3d) {
        for (const Landmark3dEntry& l : landmarks3d->landmarks) {
          if (!l.xyz) continue;
          const Eigen::Vector3d p = camera->ToCamera(*l.xyz);
          if (p.z() <= 0) continue;
          const Eigen::Vector2d px = camera->ProjectCamera(p);
          cv::drawMarker(marked, cv::Point2d(px.x(), px.y()), cv::Scalar(40, 40, 230),
                         cv::MARKER_CROSS, 3 * radius, 1, cv::LINE_AA);
        }
      }
      const std::string stem = fs::path(name).stem().string();
      WriteImageAtomic(out / (stem + "_landmarks.jpg"), marked);
      figure << "<figure><img src='" << EscapeMarkup(stem) << "_landmarks.jpg' width='"
             << small.cols << "'><figcaption>" << EscapeMarkup(name) << "</figcaption></figure>\n";
      if (camera && fitted && fitted_world) {
        cv::Mat overlay = small.clone();
        DrawShadedMesh(*camera, *fitted_world, fitted->faces, {},
                       0.55, &overlay);
        WriteImageAtomic(out / (stem + "_fitted.jpg"), overlay);
        figure << "<figure><img src='" << EscapeMarkup(stem) << "_fitted.jpg' width='" << small.cols
               << "'><figcaption>" << EscapeMarkup(name)
               << ": fitted model</figcaption></figure>\n";
      }
      figures[i] = figure.str();
    });
    for (int i = 0; i < num_photos; ++i) {
      if (!was_read[i]) continue;
      context.AddInput(records[i].value("path", ""));
      html << figures[i];
    }
  }
  html << "<p><small>headfit " << HEADFIT_VERSION << "</small></p>\n</body></html>\n";
  WriteFileAtomic(out / "index.html", html.str());
  context.summary = {{"index", (out / "index.html").string()}};
  LogInfo("report: " + (out / "index.html").string());
}

}  // namespace headfit
