// Where headfit finds its own data files (configs/, sample_data/model), so
// that one binary works from the build folder, from an install prefix (also
// after the prefix was moved or copied) and under an explicit override.
#ifndef HEADFIT_CORE_DATA_DIR_H_
#define HEADFIT_CORE_DATA_DIR_H_

#include <filesystem>
#include <string>

namespace headfit {

// The file `relative` (e.g. "configs/default.yaml") of headfit's data,
// looked up in this order:
//   1. $HEADFIT_DATA_DIR, when set: the file must be there (an override that
//      silently fell through to another copy would hide a typo);
//   2. the installed data beside the running executable,
//      <dir of /proc/self/exe>/../share/headfit (the relative path from
//      CMake's bin to share/headfit, so a relocated prefix works);
//   3. the source tree headfit was built from (running from build/).
// Throws InputError naming the file and every place tried.
std::filesystem::path FindDataFile(const std::filesystem::path& relative);

// The folder of the running executable; empty if /proc cannot tell.
std::filesystem::path ExecutableDir();

namespace internal {

// FindDataFile with its three places given, for tests. `env_dir` is the
// value of HEADFIT_DATA_DIR or nullptr when it is unset.
std::filesystem::path FindDataFileIn(const std::filesystem::path& relative, const char* env_dir,
                                     const std::filesystem::path& installed_dir,
                                     const std::filesystem::path& source_dir);

}  // namespace internal
}  // namespace headfit

#endif  // HEADFIT_CORE_DATA_DIR_H_
