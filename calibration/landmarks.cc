#include "calibration/landmarks.h"

#include <cmath>
#include <sstream>

#include "core/config.h"
#include "core/error.h"
#include "core/file_format.h"
#include "core/file_util.h"

namespace headfit {

namespace {

std::string Trim(const std::string& text) {
  const auto begin = text.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return "";
  const auto end = text.find_last_not_of(" \t\r\n");
  return text.substr(begin, end - begin + 1);
}

}  // namespace

ImageLandmarks ReadPtsFile(const std::filesystem::path& path) {
  const std::string text = ReadFileToString(path);
  std::istringstream stream(text);
  std::string line;
  int line_number = 0;
  int declared = -1;
  bool in_points = false;
  bool closed = false;
  std::vector<Eigen::Vector2d> read;
  auto fail = [&](const std::string& problem) {
    throw InputError(path.string() + ":" + std::to_string(line_number) + ": " + problem);
  };
  while (std::getline(stream, line)) {
    ++line_number;
    const std::string trimmed = Trim(line);
    if (trimmed.empty()) continue;
    if (!in_points) {
      if (trimmed == "{") {
        in_points = true;
      } else if (trimmed.rfind("n_points:", 0) == 0) {
        try {
          declared = std::stoi(trimmed.substr(9));
        } catch (const std::exception&) {
          fail("bad n_points line '" + trimmed + "'");
        }
      } else if (trimmed.rfind("version:", 0) != 0) {
        fail("unexpected header line '" + trimmed + "' (want version:, n_points:, {)");
      }
      continue;
    }
    if (trimmed == "}") {
      closed = true;
      break;
    }
    std::istringstream fields(trimmed);
    double x = 0, y = 0;
    std::string rest;
    if (!(fields >> x >> y) || (fields >> rest) || !std::isfinite(x) || !std::isfinite(y)) {
      fail("expected two numbers 'x y', got '" + trimmed + "'");
    }
    read.emplace_back(x - 1.0, y - 1.0);  // 300-W is 1-based
  }
  if (!in_points) fail("no '{' point block");
  if (!closed) fail("point block not closed with '}'");
  if (declared != kNumLandmarks) {
    throw InputError(path.string() + ": n_points is " + std::to_string(declared) +
                     ", headfit needs the 68-point iBUG scheme");
  }
  if (static_cast<int>(read.size()) != declared) {
    throw InputError(path.string() + ": n_points says " + std::to_string(declared) +
                     " but the block has " + std::to_string(read.size()) + " points");
  }
  ImageLandmarks landmarks;
  landmarks.backend = "file";
  landmarks.detector = "annotation";
  for (int i = 0; i < kNumLandmarks; ++i) landmarks.points[i] = Landmark2d{read[i], 1.0};
  return landmarks;
}

void WritePtsFile(const std::filesystem::path& path, const ImageLandmarks& landmarks) {
  std::ostringstream out;
  out.precision(10);
  out << "version: 1\nn_points:  " << kNumLandmarks << "\n{\n";
  for (int i = 0; i < kNumLandmarks; ++i) {
    if (!landmarks.points[i]) {
      throw InputError(path.string() + ": point " + std::to_string(i + 1) +
                       " is missing; .pts files cannot hold missing points");
    }
    out << landmarks.points[i]->xy.x() + 1.0 << ' ' << landmarks.points[i]->xy.y() + 1.0 << '\n';
  }
  out << "}\n";
  WriteFileAtomic(path, out.str());
}

ImageLandmarks ReadLandmarksJsonFile(const std::filesystem::path& path) {
  ImageLandmarks landmarks = LandmarksFromJson(ReadJsonFile(path), path.string());
  landmarks.backend = "file";
  landmarks.detector = "annotation";
  return landmarks;
}

std::map<std::string, ImageLandmarks> ReadTruthLandmarks(const std::filesystem::path& path) {
  const Json json = ReadJsonFile(path);
  if (!json.contains("views") || !json.at("views").is_object()) {
    throw InputError(path.string() + ": expected {\"views\": {name: {...}}}");
  }
  std::map<std::string, ImageLandmarks> result;
  for (const auto& [name, view] : json.at("views").items()) {
    const std::string source = path.string() + ": view '" + name + "'";
    if (!view.contains("landmarks") || !view.at("landmarks").is_array() ||
        view.at("landmarks").size() != kNumLandmarks) {
      throw InputError(source + ": \"landmarks\" must be a list of 68 [x, y, visible]");
    }
    ImageLandmarks landmarks;
    landmarks.backend = "truth";
    landmarks.detector = "annotation";
    for (int i = 0; i < kNumLandmarks; ++i) {
      const Json& entry = view.at("landmarks")[i];
      if (!entry.is_array() || entry.size() != 3) {
        throw InputError(source + ": landmark " + std::to_string(i) + " must be [x, y, visible]");
      }
      const bool visible =
          entry[2].is_boolean() ? entry[2].get<bool>() : entry[2].get<double>() > 0;
      if (!visible) continue;
      landmarks.points[i] = Landmark2d{{entry[0].get<double>(), entry[1].get<double>()}, 1.0};
    }
    result[name] = landmarks;
  }
  return result;
}

std::optional<std::filesystem::path> FindAnnotationFile(const std::filesystem::path& photo) {
  for (const std::string suffix : {".pts", ".landmarks.json"}) {
    auto candidate = photo.parent_path() / (photo.stem().string() + suffix);
    if (std::filesystem::is_regular_file(candidate)) return candidate;
  }
  return std::nullopt;
}

ImageLandmarks ReadAnnotationFile(const std::filesystem::path& path) {
  if (path.extension() == ".pts") return ReadPtsFile(path);
  if (path.extension() == ".json") return ReadLandmarksJsonFile(path);
  throw InputError(path.string() + ": unknown annotation format (want .pts or .json)");
}

double NormalizedMeanError(const ImageLandmarks& estimate, const ImageLandmarks& reference) {
  const auto& left = reference.points[36];
  const auto& right = reference.points[45];
  if (!left || !right) {
    throw InputError("reference landmarks lack the outer eye corners (37, 46)");
  }
  const double normaliser = (left->xy - right->xy).norm();
  double sum = 0;
  int count = 0;
  for (int i = 0; i < kNumLandmarks; ++i) {
    if (!estimate.points[i] || !reference.points[i]) continue;
    sum += (estimate.points[i]->xy - reference.points[i]->xy).norm();
    ++count;
  }
  if (count == 0 || normaliser <= 0) {
    throw InputError("no landmarks in common to compare");
  }
  return sum / count / normaliser;
}

void LandmarksOptions::Check() const {
  Schema().CheckValues(*this);
  CheckOption(detect_max_side_px >= detect_min_side_px, "landmarks.detect_max_side_px",
              "must be >= landmarks.detect_min_side_px");
}

const OptionSchema<LandmarksOptions>& LandmarksOptions::Schema() {
  using O = LandmarksOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("landmarks")
          .Text("backend", &O::backend, {"auto", "dlib", "file", "truth"},
                "Where the 68 landmarks come from: an annotation beside a photo when present, "
                "else dlib; always dlib; annotations required; or synth's truth.json.")
          .Text("dlib_model", &O::dlib_model, {},
                "dlib's 68-point shape predictor (Debian libdlib-data).")
          .Number("detect_min_side_px", &O::detect_min_side_px, Range::AtLeast(64),
                  "Photos are scaled up for detection until the shorter side has this many "
                  "pixels: dlib's frontal detector misses faces under about 80 px.")
          .Number("detect_max_side_px", &O::detect_max_side_px, Range::AtLeast(64),
                  "Photos are scaled down for detection above this shorter side (speed).")
          .Number("dlib_adjust_threshold", &O::dlib_adjust_threshold, Range::Any(),
                  "dlib detector threshold adjustment: lower finds more, less certain faces.")
          .Flag("profile_fallback", &O::profile_fallback,
                "Try OpenCV's profile cascade (and its mirror) when dlib finds no face.")
          .Text("profile_cascade", &O::profile_cascade, {},
                "The profile cascade (Debian opencv-data).")
          .Flag("neighbour_fallback", &O::neighbour_fallback,
                "When no detector finds the face, predict its box from the neighbouring views "
                "(in name order); it places the masks, the geometry decides the landmarks.")
          .Number("min_images_with_face", &O::min_images_with_face, Range::AtLeast(0),
                  "Fewer photos with landmarks than this is an error.")
          .Number("overlay_point_radius", &O::overlay_point_radius, Range::Open(0, 0.2),
                  "Radius of the overlay points, fraction of the face box.");
  return schema;
}

LandmarksOptions LandmarksOptions::FromConfig(const Config& config) {
  return ReadOptions<LandmarksOptions>(config);
}

}  // namespace headfit
