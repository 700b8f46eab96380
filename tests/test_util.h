// Running the headfit executable from end-to-end tests.
#ifndef HEADFIT_TESTS_TEST_UTIL_H_
#define HEADFIT_TESTS_TEST_UTIL_H_

#include <sys/types.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace headfit::testing {

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

// Runs `headfit <arguments>` through the shell (arguments are shell-quoted by
// the caller) and captures its output.
CommandResult RunHeadfit(const std::string& arguments);

// A process run without a shell, with stdout and stderr kept apart.
struct ProcessResult {
  int exit_code = -1;   // the exit status, when the process exited
  int term_signal = 0;  // the signal that ended it, 0 when it exited
  std::string out;
  std::string err;
  double seconds = 0.0;
  pid_t pid = 0;        // of the headfit process
  long max_rss_kb = 0;  // its peak resident memory
};

// Options of a process started by the helpers below.
struct ProcessOptions {
  // "NAME=value" entries added to (or replacing in) the environment.
  std::vector<std::string> env;
  // A command put before the headfit executable (e.g. setpriv ... to run as
  // another user); looked up on PATH.
  std::vector<std::string> prefix;
};

// Runs `headfit args...` directly (execv, so paths with spaces or non-ASCII
// characters need no quoting) and waits for it.
ProcessResult RunHeadfitProcess(const std::vector<std::string>& args,
                                const ProcessOptions& options = {});

// Starts `headfit args...` in the background with stdout and stderr going to
// files beside `capture_prefix` (".out", ".err"); returns its pid.
pid_t StartHeadfit(const std::vector<std::string>& args, const std::string& capture_prefix,
                   const ProcessOptions& options = {});
// Waits for a process from StartHeadfit and reads its captured output.
ProcessResult WaitHeadfit(pid_t pid, const std::string& capture_prefix);

// Files and folders under `dir` named like an unfinished atomic write
// (core/file_util.h IsTemporaryPath).
std::vector<std::filesystem::path> FindTemporaryFiles(const std::filesystem::path& dir);

// SHA-256 of every regular file under `dir`, keyed by the path relative to it
// (empty when `dir` does not exist).
std::map<std::string, std::string> HashTree(const std::filesystem::path& dir);

// The non-empty lines of `text`.
std::vector<std::string> NonEmptyLines(const std::string& text);

}  // namespace headfit::testing

#endif  // HEADFIT_TESTS_TEST_UTIL_H_
