// Console and stage-log output. Messages go to stderr (stdout carries only
// results a user may pipe), and to the current stage's log file if one is set.
#ifndef HEADFIT_CORE_LOG_H_
#define HEADFIT_CORE_LOG_H_

#include <chrono>
#include <filesystem>
#include <string>

namespace headfit {

enum class Verbosity { kQuiet = 0, kNormal = 1, kVerbose = 2 };

void SetVerbosity(Verbosity verbosity);
Verbosity GetVerbosity();

void LogInfo(const std::string& message);     // shown unless --quiet
void LogVerbose(const std::string& message);  // shown with --verbose
void LogWarning(const std::string& message);  // always shown, "warning: "

// While alive on this thread, warnings reach the console only with
// --verbose (the stage log still gets them): for work on a copy of the
// user's data, such as the uncertainty's resampled faces, whose warnings
// are not about the user's photos.
class ScopedWarningsAsVerbose {
 public:
  ScopedWarningsAsVerbose();
  ~ScopedWarningsAsVerbose();
  ScopedWarningsAsVerbose(const ScopedWarningsAsVerbose&) = delete;
  ScopedWarningsAsVerbose& operator=(const ScopedWarningsAsVerbose&) = delete;

 private:
  bool previous_;
};

// While alive, every message is also appended to `path` (the stage log).
class ScopedLogFile {
 public:
  explicit ScopedLogFile(const std::filesystem::path& path);
  ~ScopedLogFile();
  ScopedLogFile(const ScopedLogFile&) = delete;
  ScopedLogFile& operator=(const ScopedLogFile&) = delete;
};

// Progress of a long loop on stderr: "label: 3/12 (25%)". Redraws in place on
// a terminal, prints at most every 10% otherwise; silent with --quiet.
class Progress {
 public:
  Progress(std::string label, int total);
  ~Progress();
  void Step(int count = 1);

 private:
  std::string label_;
  int total_;
  int done_ = 0;
  int last_decile_ = -1;
  bool is_tty_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace headfit

#endif  // HEADFIT_CORE_LOG_H_
