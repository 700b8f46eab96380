#include "core/log.h"

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>

namespace headfit {
namespace {

Verbosity g_verbosity = Verbosity::kNormal;
std::mutex g_mutex;
std::unique_ptr<std::ofstream> g_log_file;
thread_local bool t_warnings_as_verbose = false;

void Emit(const std::string& line, bool to_console) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (to_console) std::cerr << line << '\n' << std::flush;
  if (g_log_file) *g_log_file << line << '\n' << std::flush;
}

}  // namespace

void SetVerbosity(Verbosity verbosity) { g_verbosity = verbosity; }
Verbosity GetVerbosity() { return g_verbosity; }

void LogInfo(const std::string& message) { Emit(message, g_verbosity >= Verbosity::kNormal); }
void LogVerbose(const std::string& message) { Emit(message, g_verbosity >= Verbosity::kVerbose); }
void LogWarning(const std::string& message) {
  Emit("warning: " + message, !t_warnings_as_verbose || g_verbosity >= Verbosity::kVerbose);
}

ScopedWarningsAsVerbose::ScopedWarningsAsVerbose() : previous_(t_warnings_as_verbose) {
  t_warnings_as_verbose = true;
}
ScopedWarningsAsVerbose::~ScopedWarningsAsVerbose() { t_warnings_as_verbose = previous_; }

ScopedLogFile::ScopedLogFile(const std::filesystem::path& path) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_log_file = std::make_unique<std::ofstream>(path, std::ios::app);
}

ScopedLogFile::~ScopedLogFile() {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_log_file.reset();
}

Progress::Progress(std::string label, int total)
    : label_(std::move(label)),
      total_(total),
      is_tty_(::isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() {
  if (is_tty_ && g_verbosity >= Verbosity::kNormal && done_ > 0) std::cerr << '\n';
}

void Progress::Step(int count) {
  done_ += count;
  if (g_verbosity < Verbosity::kNormal || total_ <= 0) return;
  const int percent = static_cast<int>(100.0 * done_ / total_);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  char line[256];
  std::snprintf(line, sizeof(line), "%s: %d/%d (%d%%, %.1f s)", label_.c_str(), done_, total_,
                percent, seconds);
  if (is_tty_) {
    std::cerr << '\r' << line << std::flush;
  } else if (percent / 10 != last_decile_ || done_ == total_) {
    last_decile_ = percent / 10;
    std::cerr << line << '\n';
  }
}

}  // namespace headfit
