#include "pipeline/cli_util.h"

#include <iostream>

#include "core/file_util.h"
#include "core/log.h"

namespace headfit {

void AddCommonOptions(CLI::App& app, CommonOptions* options) {
  app.add_option("--config", options->config_file, "YAML file overriding configs/default.yaml");
  app.add_option("--set", options->overrides, "Override one option: stage.key=value")->take_all();
  app.add_flag("-v,--verbose", options->verbose, "More detail on stderr");
  app.add_flag("-q,--quiet", options->quiet, "Only warnings and errors on stderr");
}

void ApplyVerbosity(const CommonOptions& options) {
  if (options.quiet) SetVerbosity(Verbosity::kQuiet);
  if (options.verbose) SetVerbosity(Verbosity::kVerbose);
}

Config LoadConfig(const CommonOptions& options) { return LoadConfig(options, "", ""); }

Config LoadConfig(const CommonOptions& options, const std::string& implied_yaml,
                  const std::string& implied_source) {
  const std::filesystem::path defaults = DefaultConfigPath();
  Config config = Config::FromYamlText(ReadFileToString(defaults), defaults.string());
  if (!implied_yaml.empty()) config.MergeYamlText(implied_yaml, implied_source);
  if (!options.config_file.empty()) {
    config.MergeYamlText(ReadFileToString(options.config_file), options.config_file);
  }
  for (const std::string& assignment : options.overrides) config.ApplyOverride(assignment);
  return config;
}

std::optional<int> ParseArgs(CLI::App& app, const std::vector<std::string>& args) {
  // CLI11 takes a vector in reverse order.
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  try {
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << "headfit " << app.get_name() << ": " << e.what() << "\n"
              << "Run 'headfit " << app.get_name() << " --help' for usage.\n";
    return 2;
  }
  return std::nullopt;
}

}  // namespace headfit
