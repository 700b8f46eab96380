// Test helpers: where the repository and the read-only ../shared data are.
#ifndef HEADFIT_CORE_TESTING_H_
#define HEADFIT_CORE_TESTING_H_

#include <gtest/gtest.h>
#include <sys/types.h>

#include <filesystem>
#include <functional>
#include <initializer_list>
#include <string>

namespace headfit::testing {

std::filesystem::path SourceDir();
// ../shared/data relative to the repository root.
std::filesystem::path SharedDataDir();
// A fresh, empty temporary folder, removed when the test that made it ends
// without failing (made in SetUpTestSuite: when the suite ends; outside any
// suite: when the program ends). A failed owner keeps it and prints its path
// so the failure can be inspected; HEADFIT_KEEP_TEST_DIRS=1 keeps them all.
std::filesystem::path MakeTempDir(const std::string& name);
// As MakeTempDir, for data that several tests of the program share (a lazily
// made fixture): removed when the whole program ends without a failure.
std::filesystem::path MakeProgramTempDir(const std::string& name);
// True under CI (CI=true), where missing shared data must fail, not skip.
bool RunningUnderCi();
// True while process `pid` runs; a zombie (exited, not yet reaped by its
// parent) counts as gone, as it does for a test waiting for a process to end.
bool ProcessAlive(pid_t pid);
// `jpeg` (a JFIF/EXIF-less JPEG file's bytes) with an APP1 EXIF segment
// holding only IFD0's Orientation tag, as a phone stores a turned photo.
std::string WithExifOrientation(const std::string& jpeg, int orientation);
// Success when `text` holds every one of `parts`: a message must name the
// file, the field, the versions it is about.
::testing::AssertionResult HasAll(const std::string& text,
                                  std::initializer_list<const char*> parts);
// The message of the InputError that `action` throws; fails (and returns "")
// when it throws none.
std::string InputErrorOf(const std::function<void()>& action);

}  // namespace headfit::testing

// Skips the test when ../shared/data/<relative> is absent, except under CI
// where the absence is a failure (no test may skip silently there).
#define HEADFIT_REQUIRE_SHARED(relative)                                               \
  do {                                                                                 \
    const auto headfit_shared_path = ::headfit::testing::SharedDataDir() / (relative); \
    if (!std::filesystem::exists(headfit_shared_path)) {                               \
      if (::headfit::testing::RunningUnderCi()) {                                      \
        FAIL() << "CI=true but shared data is missing: " << headfit_shared_path;       \
      }                                                                                \
      GTEST_SKIP() << "shared data not found at " << headfit_shared_path               \
                   << " (tests read ../shared/data beside the repository)";            \
    }                                                                                  \
  } while (0)

#endif  // HEADFIT_CORE_TESTING_H_
