#include "core/config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "core/data_dir.h"
#include "core/error.h"
#include "core/file_util.h"

namespace headfit {
namespace {

using Json = nlohmann::json;

// YAML scalars are untyped text; infer bool/int/double/string like YAML 1.2.
Json ScalarToJson(const YAML::Node& node) {
  if (node.Tag() == "!") return node.as<std::string>();  // quoted: a string
  const std::string text = node.Scalar();
  if (text == "true" || text == "True") return true;
  if (text == "false" || text == "False") return false;
  if (text == "null" || text == "~" || text.empty()) return nullptr;
  {
    char* end = nullptr;
    errno = 0;
    const long long value = std::strtoll(text.c_str(), &end, 10);
    if (end != text.c_str() && *end == '\0' && errno == 0) return value;
  }
  {
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (end != text.c_str() && *end == '\0') return value;
  }
  return text;
}

Json YamlToJson(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Map: {
      Json object = Json::object();
      for (const auto& item : node) {
        object[item.first.as<std::string>()] = YamlToJson(item.second);
      }
      return object;
    }
    case YAML::NodeType::Sequence: {
      Json array = Json::array();
      for (const auto& item : node) array.push_back(YamlToJson(item));
      return array;
    }
    case YAML::NodeType::Scalar:
      return ScalarToJson(node);
    default:
      return nullptr;
  }
}

std::string TypeName(const Json& value) {
  if (value.is_boolean()) return "a boolean";
  if (value.is_number_integer()) return "an integer";
  if (value.is_number()) return "a number";
  if (value.is_string()) return "a string";
  if (value.is_array()) return "a list";
  if (value.is_object()) return "a section";
  return "null";
}

// Whether `value` may replace `current` (the schema's type).
bool Compatible(const Json& current, const Json& value) {
  if (current.is_null() || value.is_null()) return true;  // optional values
  if (current.is_boolean()) return value.is_boolean();
  if (current.is_number_integer()) return value.is_number_integer();
  if (current.is_number()) return value.is_number();
  if (current.is_string()) return value.is_string();
  if (current.is_array()) return value.is_array();
  if (current.is_object()) return value.is_object();
  return false;
}

void MergeInto(Json* target, const Json& source, const std::string& prefix,
               const std::string& origin, bool define_new) {
  if (!source.is_object()) {
    throw InputError(origin + ": expected a mapping of sections");
  }
  for (auto it = source.begin(); it != source.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (!target->contains(it.key())) {
      if (!define_new) {
        throw InputError(origin + ": unknown option '" + key + "'");
      }
      (*target)[it.key()] = it.value();
      continue;
    }
    Json& current = (*target)[it.key()];
    if (current.is_object() && it.value().is_object()) {
      MergeInto(&current, it.value(), key, origin, define_new);
      continue;
    }
    if (current.is_string() && it.value().is_boolean()) {
      // A choice such as "auto" | "true" | "false" also takes YAML's booleans.
      current = it.value().get<bool>() ? "true" : "false";
      continue;
    }
    if (!Compatible(current, it.value())) {
      throw InputError(origin + ": option '" + key + "' must be " + TypeName(current) + ", got " +
                       TypeName(it.value()));
    }
    if (current.is_number_float() && it.value().is_number_integer()) {
      current = it.value().get<double>();
    } else {
      current = it.value();
    }
  }
}

Json ParseYaml(const std::string& text, const std::string& source) {
  try {
    YAML::Node node = YAML::Load(text);
    if (node.IsNull()) return Json::object();
    return YamlToJson(node);
  } catch (const YAML::Exception& e) {
    throw InputError(source + ": invalid YAML: " + e.what());
  }
}

}  // namespace

Config Config::FromYamlText(const std::string& yaml, const std::string& source) {
  Config config;
  MergeInto(&config.root_, ParseYaml(yaml, source), "", source, /*define_new=*/true);
  return config;
}

void Config::MergeYamlText(const std::string& yaml, const std::string& source) {
  MergeInto(&root_, ParseYaml(yaml, source), "", source, /*define_new=*/false);
}

void Config::ApplyOverride(const std::string& assignment) {
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw InputError("--set " + assignment + ": expected stage.key=value");
  }
  const std::string key = assignment.substr(0, eq);
  const std::string value_text = assignment.substr(eq + 1);
  // Build {"a": {"b": value}} from "a.b" and merge it like a user file.
  Json value;
  try {
    YAML::Node node = YAML::Load(value_text.empty() ? "''" : value_text);
    value = YamlToJson(node);
  } catch (const YAML::Exception& e) {
    throw InputError("--set " + assignment + ": cannot parse value: " + e.what());
  }
  Json nested = value;
  std::string rest = key;
  std::vector<std::string> parts;
  std::stringstream stream(key);
  std::string part;
  while (std::getline(stream, part, '.')) {
    if (part.empty()) throw InputError("--set " + assignment + ": empty key part");
    parts.push_back(part);
  }
  for (auto it = parts.rbegin(); it != parts.rend(); ++it) {
    Json wrapper = Json::object();
    wrapper[*it] = nested;
    nested = wrapper;
  }
  MergeInto(&root_, nested, "", "--set " + assignment, /*define_new=*/false);
}

Config Config::Load(const std::filesystem::path& defaults,
                    const std::optional<std::filesystem::path>& user,
                    const std::vector<std::string>& overrides) {
  Config config = FromYamlText(ReadFileToString(defaults), defaults.string());
  if (user && !user->empty()) {
    config.MergeYamlText(ReadFileToString(*user), user->string());
  }
  for (const std::string& assignment : overrides) config.ApplyOverride(assignment);
  return config;
}

const Json& Config::Lookup(const std::string& key) const {
  const Json* node = &root_;
  std::stringstream stream(key);
  std::string part;
  while (std::getline(stream, part, '.')) {
    if (!node->is_object() || !node->contains(part)) {
      throw InputError("configuration has no option '" + key + "'");
    }
    node = &(*node)[part];
  }
  return *node;
}

bool Config::Has(const std::string& key) const {
  try {
    Lookup(key);
    return true;
  } catch (const InputError&) {
    return false;
  }
}

double Config::GetDouble(const std::string& key) const {
  const Json& value = Lookup(key);
  if (!value.is_number()) throw InputError("option '" + key + "' must be a number");
  const double result = value.get<double>();
  if (!std::isfinite(result)) throw InputError("option '" + key + "' must be finite");
  return result;
}

int Config::GetInt(const std::string& key) const {
  const Json& value = Lookup(key);
  if (!value.is_number_integer()) {
    throw InputError("option '" + key + "' must be an integer");
  }
  const long long result = value.get<long long>();
  if (result < -2147483647LL || result > 2147483647LL) {
    throw InputError("option '" + key + "' is out of the integer range");
  }
  return static_cast<int>(result);
}

bool Config::GetBool(const std::string& key) const {
  const Json& value = Lookup(key);
  if (!value.is_boolean()) throw InputError("option '" + key + "' must be true or false");
  return value.get<bool>();
}

std::string Config::GetString(const std::string& key) const {
  const Json& value = Lookup(key);
  if (value.is_null()) return "";
  if (!value.is_string()) throw InputError("option '" + key + "' must be a string");
  return value.get<std::string>();
}

std::vector<double> Config::GetDoubleList(const std::string& key) const {
  const Json& value = Lookup(key);
  if (!value.is_array()) throw InputError("option '" + key + "' must be a list");
  std::vector<double> result;
  for (const Json& item : value) {
    if (!item.is_number()) throw InputError("option '" + key + "' must list numbers");
    result.push_back(item.get<double>());
  }
  return result;
}

std::vector<std::string> Config::GetStringList(const std::string& key) const {
  const Json& value = Lookup(key);
  if (!value.is_array()) throw InputError("option '" + key + "' must be a list");
  std::vector<std::string> result;
  for (const Json& item : value) {
    if (!item.is_string()) throw InputError("option '" + key + "' must list strings");
    result.push_back(item.get<std::string>());
  }
  return result;
}

nlohmann::json Config::Section(const std::string& stage) const {
  if (!root_.contains(stage)) return nlohmann::json::object();
  return root_[stage];
}

namespace {

void EmitYaml(const Json& value, YAML::Emitter* out) {
  if (value.is_object()) {
    *out << YAML::BeginMap;
    for (auto it = value.begin(); it != value.end(); ++it) {
      *out << YAML::Key << it.key() << YAML::Value;
      EmitYaml(it.value(), out);
    }
    *out << YAML::EndMap;
  } else if (value.is_array()) {
    *out << YAML::Flow << YAML::BeginSeq;
    for (const Json& item : value) EmitYaml(item, out);
    *out << YAML::EndSeq;
  } else if (value.is_boolean()) {
    *out << value.get<bool>();
  } else if (value.is_number_integer()) {
    *out << value.get<long long>();
  } else if (value.is_number()) {
    std::ostringstream text;
    text.precision(17);
    text << value.get<double>();
    std::string s = text.str();
    if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
    *out << s;
  } else if (value.is_string()) {
    *out << YAML::DoubleQuoted << value.get<std::string>();
  } else {
    *out << YAML::Null;
  }
}

}  // namespace

std::string Config::ToYaml() const {
  YAML::Emitter out;
  EmitYaml(root_, &out);
  return std::string(out.c_str()) + "\n";
}

std::filesystem::path DefaultConfigPath() {
  if (const char* env = std::getenv("HEADFIT_DEFAULT_CONFIG")) return env;
  return FindDataFile("configs/default.yaml");
}

void CheckOption(bool ok, const std::string& key, const std::string& problem) {
  if (!ok) throw InputError("option '" + key + "': " + problem);
}

}  // namespace headfit
