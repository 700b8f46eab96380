// Fuzzes the configuration parser: the shipped defaults overlaid with
// arbitrary YAML either merge or throw InputError.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/config.h"
#include "core/error.h"
#include "core/file_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // Parsed once, not per input (7x more inputs per second).
  static const headfit::Config defaults = headfit::Config::FromYamlText(
      headfit::ReadFileToString(headfit::DefaultConfigPath()), "default.yaml");
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    headfit::Config config = defaults;
    config.MergeYamlText(text, "fuzz.yaml");
    config.ToYaml();
  } catch (const headfit::InputError&) {
  }
  try {
    headfit::Config config = defaults;
    config.ApplyOverride(text);
  } catch (const headfit::InputError&) {
  }
  return 0;
}
