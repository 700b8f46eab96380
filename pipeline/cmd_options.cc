// `headfit options [SECTION] [--yaml]`: every option with its default, its
// valid values and what it does, from the options' declarations.
#include <CLI/CLI.hpp>
#include <iostream>

#include "core/error.h"
#include "pipeline/cli_util.h"
#include "pipeline/commands.h"
#include "pipeline/stage.h"

namespace headfit {

int RunOptionsCommand(const Args& args) {
  CLI::App app(
      "Every option of every stage (or of SECTION): its key, default, valid values and what "
      "it does. --yaml writes configs/default.yaml, which is generated from the same "
      "declarations.",
      "options");
  std::string section;
  bool yaml = false;
  app.add_option("SECTION", section, "Only this section (model, ingest, landmarks, ...)");
  app.add_flag("--yaml", yaml, "Write the default configuration as YAML instead");
  if (auto code = ParseArgs(app, args)) return *code;

  if (yaml) {
    if (!section.empty()) throw InputError("options: --yaml writes every section, not one");
    std::cout << DefaultOptionsYaml();
    return 0;
  }
  bool found = section.empty();
  std::string current;
  for (const OptionList* list : AllOptionSchemas()) {
    if (!section.empty() && list->section() != section) continue;
    found = true;
    if (list->section() != current) {
      std::cout << (current.empty() ? "" : "\n") << list->section() << ":\n";
      current = list->section();
    }
    for (const OptionInfo& info : list->Describe()) {
      std::cout << "  " << current << "." << info.key << " = " << info.default_value.dump();
      if (!info.values.empty()) std::cout << "  (" << info.values << ")";
      std::cout << "\n      " << info.doc << "\n";
    }
  }
  if (!found) throw InputError("options: no section '" + section + "'");
  return 0;
}

}  // namespace headfit
