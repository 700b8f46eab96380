#include "core/testing.h"

#include <unistd.h>

#include <cstdlib>

namespace headfit::testing {

std::filesystem::path SourceDir() { return HEADFIT_SOURCE_DIR; }

std::filesystem::path SharedDataDir() {
  if (const char* env = std::getenv("HEADFIT_SHARED_DIR")) {
    return std::filesystem::path(env) / "data";
  }
  return (SourceDir() / ".." / "shared" / "data").lexically_normal();
}

std::filesystem::path MakeTempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("headfit-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

bool RunningUnderCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

}  // namespace headfit::testing
