#include "models/morph_model.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

#include "core/error.h"
#include "models/landmarks_io.h"

namespace headfit {
namespace {

bool ParseNumber(const std::string& token, double* value) {
  const char* end = token.data() + token.size();
  auto result = std::from_chars(token.data(), end, *value);
  return result.ec == std::errc() && result.ptr == end;
}

std::string StripComment(const std::string& line) {
  std::string out = line.substr(0, line.find('#'));
  while (!out.empty() && (out.back() == '\r' || out.back() == ' ' || out.back() == '\t')) {
    out.pop_back();
  }
  return out;
}

double RequireNumber(const Json& object, const char* key, const std::string& where) {
  if (!object.contains(key) || !object[key].is_number()) {
    throw InputError(where + ": \"" + key + "\" must be a number");
  }
  const double value = object[key].get<double>();
  if (!std::isfinite(value)) throw InputError(where + ": \"" + key + "\" is not finite");
  return value;
}

std::string OptionalString(const Json& object, const char* key, const std::string& fallback,
                           const std::string& where) {
  if (!object.contains(key)) return fallback;
  if (!object[key].is_string()) {
    throw InputError(where + ": \"" + key + "\" must be a string");
  }
  return object[key].get<std::string>();
}

}  // namespace

SparseDelta ReadTargetFile(const std::filesystem::path& path, int num_vertices) {
  return ParseTarget(ReadFileToString(path), path, num_vertices);
}

SparseDelta ParseTarget(const std::string& text, const std::filesystem::path& path,
                        int num_vertices) {
  SparseDelta delta;
  delta.name = path.stem().string();
  std::istringstream lines(text);
  std::string line;
  int line_number = 0;
  while (std::getline(lines, line)) {
    ++line_number;
    const std::string content = StripComment(line);
    std::istringstream tokens(content);
    std::vector<std::string> fields;
    std::string token;
    while (tokens >> token) fields.push_back(token);
    if (fields.empty()) continue;
    const std::string where = path.string() + ":" + std::to_string(line_number);
    if (fields.size() != 4) {
      throw InputError(where + ": expected `vertex_index dx dy dz`, got " +
                       std::to_string(fields.size()) + " fields");
    }
    long index = -1;
    auto parsed = std::from_chars(fields[0].data(), fields[0].data() + fields[0].size(), index);
    if (parsed.ec != std::errc() || parsed.ptr != fields[0].data() + fields[0].size()) {
      throw InputError(where + ": vertex index '" + fields[0] + "' is not an integer");
    }
    if (index < 0 || index >= num_vertices) {
      throw InputError(where + ": vertex index " + fields[0] + " is out of range (base mesh has " +
                       std::to_string(num_vertices) + " vertices)");
    }
    Eigen::Vector3d offset;
    for (int c = 0; c < 3; ++c) {
      double value = 0.0;
      if (!ParseNumber(fields[static_cast<size_t>(c + 1)], &value) || !std::isfinite(value)) {
        throw InputError(where + ": '" + fields[static_cast<size_t>(c + 1)] +
                         "' is not a finite number");
      }
      offset[c] = value;
    }
    delta.indices.push_back(static_cast<int>(index));
    delta.offsets.push_back(offset);
  }
  return delta;
}

std::string FormatTarget(const SparseDelta& delta, const std::string& comment, int digits) {
  std::string out;
  std::istringstream comment_lines(comment);
  std::string line;
  while (std::getline(comment_lines, line)) out += "# " + line + "\n";
  char buffer[160];
  for (size_t j = 0; j < delta.indices.size(); ++j) {
    const Eigen::Vector3d& d = delta.offsets[j];
    // Print -0 as 0 so regenerated files are byte-identical across compilers.
    auto clean = [](double v) { return v == 0.0 ? 0.0 : v; };
    std::snprintf(buffer, sizeof(buffer), "%d %.*g %.*g %.*g\n", delta.indices[j], digits,
                  clean(d[0]), digits, clean(d[1]), digits, clean(d[2]));
    out += buffer;
  }
  return out;
}

Eigen::Vector3d ParseAxis(const std::string& text, const std::string& where) {
  if (text.size() == 2 && (text[0] == '+' || text[0] == '-')) {
    const double sign = text[0] == '+' ? 1.0 : -1.0;
    if (text[1] == 'x') return Eigen::Vector3d(sign, 0, 0);
    if (text[1] == 'y') return Eigen::Vector3d(0, sign, 0);
    if (text[1] == 'z') return Eigen::Vector3d(0, 0, sign);
  }
  throw InputError(where + ": axis must be one of +x -x +y -y +z -z, got \"" + text + "\"");
}

double MetersPerUnit(const std::string& units, const std::string& where) {
  if (units == "mm") return 0.001;
  if (units == "cm") return 0.01;
  if (units == "m") return 1.0;
  throw InputError(where + ": \"units\" must be mm, cm or m, got \"" + units + "\"");
}

Eigen::VectorXd ReadImportance(const std::filesystem::path& path, int num_vertices) {
  const std::string text = ReadFileToString(path);
  std::vector<double> values;
  std::istringstream lines(text);
  std::string line;
  int line_number = 0;
  while (std::getline(lines, line)) {
    ++line_number;
    std::istringstream tokens(StripComment(line));
    std::string token;
    while (tokens >> token) {
      double value = 0.0;
      if (!ParseNumber(token, &value) || !std::isfinite(value) || value < 0.0) {
        throw InputError(path.string() + ":" + std::to_string(line_number) + ": '" + token +
                         "' is not a finite non-negative number");
      }
      values.push_back(value);
    }
  }
  if (static_cast<int>(values.size()) != num_vertices) {
    throw InputError(path.string() + ": has " + std::to_string(values.size()) +
                     " values but the base mesh has " + std::to_string(num_vertices) + " vertices");
  }
  return Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

std::unique_ptr<MorphModel> MorphModel::Load(const std::filesystem::path& model_json,
                                             const Json& json) {
  const std::string where = model_json.string();
  const std::filesystem::path folder = model_json.parent_path();
  auto model = std::make_unique<MorphModel>();
  model->source_ = model_json;
  model->name_ = std::filesystem::absolute(folder).filename().string();
  if (model->name_.empty()) model->name_ = "model";
  if (OptionalString(json, "format", "", where) != "headfit-model/1") {
    throw InputError(where + ": \"format\" must be \"headfit-model/1\"");
  }
  model->name_ = OptionalString(json, "name", model->name_, where);
  model->frame_.units = OptionalString(json, "units", "mm", where);
  model->frame_.meters_per_unit = MetersPerUnit(model->frame_.units, where);
  model->frame_.up = ParseAxis(OptionalString(json, "up", "+y", where), where + ": \"up\"");
  model->frame_.forward =
      ParseAxis(OptionalString(json, "forward", "+z", where), where + ": \"forward\"");
  if (std::abs(model->frame_.up.dot(model->frame_.forward)) > 0.5) {
    throw InputError(where + ": \"up\" and \"forward\" must be different axes");
  }

  const std::string base_name = OptionalString(json, "base_mesh", "", where);
  if (base_name.empty()) throw InputError(where + ": \"base_mesh\" is required");
  Mesh base = ReadMesh(folder / base_name);
  ValidateMesh(base, (folder / base_name).string());
  const int num_vertices = base.num_vertices();
  if (json.contains("vertices") &&
      (!json["vertices"].is_number_integer() || json["vertices"].get<int>() != num_vertices)) {
    throw InputError(where + ": \"vertices\" says " + json["vertices"].dump() + " but " +
                     base_name + " has " + std::to_string(num_vertices));
  }
  model->faces_ = base.faces;

  if (!json.contains("params") || !json["params"].is_array()) {
    throw InputError(where + ": \"params\" must be an array");
  }
  std::vector<SparseDelta> deltas;
  std::vector<MorphTerm> terms;
  std::set<std::string> names;
  int k = 0;
  for (const Json& p : json["params"]) {
    const std::string at = where + ": params[" + std::to_string(k) + "]";
    if (!p.is_object()) throw InputError(at + ": must be an object");
    ParamInfo info;
    info.name = OptionalString(p, "name", "", at);
    if (info.name.empty()) throw InputError(at + ": \"name\" is required");
    const std::string named = at + " (\"" + info.name + "\")";
    if (!names.insert(info.name).second) {
      throw InputError(named + ": duplicate parameter name");
    }
    info.id = OptionalString(p, "id", info.name, named);
    info.label = OptionalString(p, "label", info.name, named);
    info.min = RequireNumber(p, "min", named);
    info.max = RequireNumber(p, "max", named);
    info.neutral = p.contains("neutral") ? RequireNumber(p, "neutral", named) : 0.0;
    if (!(info.max > info.min)) throw InputError(named + ": needs min < max");
    // alpha = (v - min) / (max - min) must stay finite.
    if (!std::isfinite(info.max - info.min)) {
      throw InputError(named + ": the range max - min overflows; use a smaller range");
    }
    if (info.neutral < info.min || info.neutral > info.max) {
      throw InputError(named + ": neutral is outside [min, max]");
    }
    if (p.contains("fitted")) {
      if (!p["fitted"].is_boolean()) throw InputError(named + ": \"fitted\" must be a boolean");
      info.fitted = p["fitted"].get<bool>();
    }
    if (!p.contains("targets") || !p["targets"].is_array() || p["targets"].empty()) {
      throw InputError(named + ": \"targets\" must be a non-empty array");
    }
    const double lo = info.min;
    const double span = info.max - info.min;
    // alpha where the raw value crosses 0: the kink of one-sided targets.
    const double zero_alpha = -lo / span;
    std::set<std::string> sides;
    for (const Json& t : p["targets"]) {
      if (!t.is_object()) throw InputError(named + ": each target must be an object");
      const std::string file = OptionalString(t, "file", "", named);
      if (file.empty()) throw InputError(named + ": a target needs \"file\"");
      const std::string side = OptionalString(t, "side", "both", named);
      if (side != "both" && side != "negative" && side != "positive") {
        throw InputError(named + ": target side must be \"negative\" or \"positive\", got \"" +
                         side + "\"");
      }
      if (!sides.insert(side).second) {
        throw InputError(named + ": two targets with side \"" + side + "\"");
      }
      const std::filesystem::path target_path = folder / file;
      if (!std::filesystem::exists(target_path)) {
        throw InputError(named + ": target file " + target_path.string() + " does not exist");
      }
      deltas.push_back(ReadTargetFile(target_path, num_vertices));
      MorphTerm term;
      term.param = k;
      term.delta = static_cast<int>(deltas.size()) - 1;
      if (side == "both") {
        term.weight.value = [lo, span](double a) { return lo + a * span; };
      } else if (side == "positive") {
        term.weight.value = [lo, span](double a) { return std::max(0.0, lo + a * span); };
        term.weight.kinks = {zero_alpha};
      } else {
        term.weight.value = [lo, span](double a) { return std::max(0.0, -(lo + a * span)); };
        term.weight.kinks = {zero_alpha};
      }
      terms.push_back(std::move(term));
    }
    if (sides.count("both") && sides.size() > 1) {
      throw InputError(named + ": mixes a two-sided target with side targets");
    }
    model->params_.push_back(info);
    ++k;
  }
  model->morphs_ = LinearMorphs(std::move(base.vertices), std::move(deltas), std::move(terms), k);

  const std::string landmarks = OptionalString(json, "landmarks", "", where);
  if (!landmarks.empty()) {
    model->landmarks_ =
        ReadLandmarkMap(folder / landmarks, num_vertices, static_cast<int>(model->faces_.rows()));
  }
  const std::string importance = OptionalString(json, "importance", "", where);
  if (!importance.empty()) {
    model->importance_ = ReadImportance(folder / importance, num_vertices);
  }
  return model;
}

Vertices MorphModel::DoEvaluate(const Eigen::VectorXd& alpha) const {
  return morphs_.Evaluate(alpha);
}

Eigen::SparseMatrix<double> MorphModel::Jacobian(const Eigen::VectorXd& alpha) const {
  return morphs_.Jacobian(alpha);
}

}  // namespace headfit
