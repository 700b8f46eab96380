#include "core/data_dir.h"

#include <cstdlib>
#include <system_error>

#include "core/error.h"

namespace headfit {

std::filesystem::path ExecutableDir() {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::filesystem::path() : exe.parent_path();
}

namespace internal {

std::filesystem::path FindDataFileIn(const std::filesystem::path& relative, const char* env_dir,
                                     const std::filesystem::path& installed_dir,
                                     const std::filesystem::path& source_dir) {
  std::error_code ec;
  if (env_dir != nullptr && *env_dir != '\0') {
    const std::filesystem::path path = std::filesystem::path(env_dir) / relative;
    if (std::filesystem::exists(path, ec)) return path;
    throw InputError("HEADFIT_DATA_DIR=" + std::string(env_dir) + ": headfit's data file " +
                     relative.string() + " is not there (" + path.string() +
                     "); point it to a folder holding configs/ and sample_data/ "
                     "(an install's share/headfit) or unset it");
  }
  std::string tried;
  for (const std::filesystem::path& dir : {installed_dir, source_dir}) {
    if (dir.empty()) continue;
    const std::filesystem::path path = (dir / relative).lexically_normal();
    if (std::filesystem::exists(path, ec)) return path;
    tried += (tried.empty() ? "" : ", ") + path.string();
  }
  throw InputError("headfit's data file " + relative.string() + " was not found (tried " + tried +
                   "); reinstall headfit or set HEADFIT_DATA_DIR to its share/headfit folder");
}

}  // namespace internal

std::filesystem::path FindDataFile(const std::filesystem::path& relative) {
  const std::filesystem::path exe_dir = ExecutableDir();
  return internal::FindDataFileIn(
      relative, std::getenv("HEADFIT_DATA_DIR"),
      exe_dir.empty() ? exe_dir : exe_dir / HEADFIT_INSTALL_DATA_RELATIVE, HEADFIT_SOURCE_DIR);
}

}  // namespace headfit
