// Layered configuration: configs/default.yaml (which declares every option,
// and so is also the schema) <- a user YAML file <- `--set stage.key=value`.
//
// An option is addressed by a dotted key such as "fit.solver". Unknown keys,
// values of the wrong type (the default's type decides) and malformed
// overrides throw InputError naming the key and the file or flag. Range
// checks belong to each stage's XxxOptions::Check().
#ifndef HEADFIT_CORE_CONFIG_H_
#define HEADFIT_CORE_CONFIG_H_

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace headfit {

class Config {
 public:
  Config() = default;

  // `defaults` must exist; `user` may be empty (none). `overrides` are
  // "stage.key=value" strings, values parsed as YAML scalars/flow lists.
  static Config Load(const std::filesystem::path& defaults,
                     const std::optional<std::filesystem::path>& user,
                     const std::vector<std::string>& overrides);

  // Builds from YAML text (for tests and embedded defaults).
  static Config FromYamlText(const std::string& yaml, const std::string& source);

  // Overlays YAML text / one "a.b=value" override onto this config.
  void MergeYamlText(const std::string& yaml, const std::string& source);
  void ApplyOverride(const std::string& assignment);

  bool Has(const std::string& key) const;
  double GetDouble(const std::string& key) const;
  int GetInt(const std::string& key) const;
  bool GetBool(const std::string& key) const;
  std::string GetString(const std::string& key) const;
  std::vector<double> GetDoubleList(const std::string& key) const;
  std::vector<std::string> GetStringList(const std::string& key) const;

  // The options of one stage (top-level section) as JSON, for manifests.
  nlohmann::json Section(const std::string& stage) const;
  const nlohmann::json& AsJson() const { return root_; }
  std::string ToYaml() const;

 private:
  const nlohmann::json& Lookup(const std::string& key) const;
  nlohmann::json root_ = nlohmann::json::object();
};

// The default configuration shipped with headfit (configs/default.yaml, found
// by FindDataFile), or the file $HEADFIT_DEFAULT_CONFIG names.
std::filesystem::path DefaultConfigPath();

// Helpers for Check() implementations: throw InputError("<key>: ...").
void CheckOption(bool ok, const std::string& key, const std::string& problem);

}  // namespace headfit

#endif  // HEADFIT_CORE_CONFIG_H_
