// Small helpers shared by the `headfit` subcommands.
#ifndef HEADFIT_PIPELINE_CLI_UTIL_H_
#define HEADFIT_PIPELINE_CLI_UTIL_H_

#include <CLI/CLI.hpp>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/config.h"

namespace headfit {

// --config FILE, --set key=value..., --verbose, --quiet.
struct CommonOptions {
  std::string config_file;
  std::vector<std::string> overrides;
  bool verbose = false;
  bool quiet = false;
};
void AddCommonOptions(CLI::App& app, CommonOptions* options);
// Applies --verbose/--quiet.
void ApplyVerbosity(const CommonOptions& options);
// defaults <- --config <- --set.
Config LoadConfig(const CommonOptions& options);
// defaults <- `implied_yaml` (defaults a command's own flag implies, named
// `implied_source` in errors) <- --config <- --set: what the user writes wins.
Config LoadConfig(const CommonOptions& options, const std::string& implied_yaml,
                  const std::string& implied_source);

// Parses `args` (without program and command name). Returns an exit code
// when the process should stop (help shown: 0; bad usage: 2).
std::optional<int> ParseArgs(CLI::App& app, const std::vector<std::string>& args);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_CLI_UTIL_H_
