#include "tests/test_util.h"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <sstream>

#include "core/file_util.h"

extern char** environ;

namespace headfit::testing {

CommandResult RunHeadfit(const std::string& arguments) {
  CommandResult result;
  const std::string command = std::string("'") + HEADFIT_EXECUTABLE + "' " + arguments + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  std::array<char, 4096> buffer{};
  size_t n = 0;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) {
    result.output.append(buffer.data(), n);
  }
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

namespace {

std::string ReadIfExists(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return "";
  return ReadFileToString(path);
}

}  // namespace

pid_t StartHeadfit(const std::vector<std::string>& args, const std::string& capture_prefix,
                   const ProcessOptions& options) {
  std::vector<std::string> argv_strings = options.prefix;
  argv_strings.push_back(HEADFIT_EXECUTABLE);
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_strings) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::vector<std::string> env_strings = options.env;
  for (char** e = environ; *e; ++e) {
    const std::string entry(*e);
    const std::string name = entry.substr(0, entry.find('='));
    bool replaced = false;
    for (const auto& own : options.env) replaced = replaced || own.rfind(name + "=", 0) == 0;
    if (!replaced) env_strings.push_back(entry);
  }
  std::vector<char*> envp;
  for (auto& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string out_path = capture_prefix + ".out";
  const std::string err_path = capture_prefix + ".err";

  const pid_t pid = fork();
  if (pid == 0) {
    const int out = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int in = open("/dev/null", O_RDONLY);
    if (out < 0 || err < 0 || in < 0) _exit(126);
    dup2(in, STDIN_FILENO);
    dup2(out, STDOUT_FILENO);
    dup2(err, STDERR_FILENO);
    // execvpe: the prefix command (setpriv, env) is looked up on PATH.
    execvpe(argv[0], argv.data(), envp.data());
    _exit(127);
  }
  return pid;
}

ProcessResult WaitHeadfit(pid_t pid, const std::string& capture_prefix) {
  ProcessResult result;
  result.pid = pid;
  int status = 0;
  struct rusage usage {};
  while (wait4(pid, &status, 0, &usage) < 0 && errno == EINTR) {
  }
  result.max_rss_kb = usage.ru_maxrss;
  if (WIFEXITED(status)) {
    result.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    result.term_signal = WTERMSIG(status);
  }
  result.out = ReadIfExists(capture_prefix + ".out");
  result.err = ReadIfExists(capture_prefix + ".err");
  std::error_code ec;
  std::filesystem::remove(capture_prefix + ".out", ec);
  std::filesystem::remove(capture_prefix + ".err", ec);
  return result;
}

ProcessResult RunHeadfitProcess(const std::vector<std::string>& args,
                                const ProcessOptions& options) {
  static int counter = 0;
  const std::string prefix =
      (std::filesystem::temp_directory_path() /
       ("headfit-capture-" + std::to_string(getpid()) + "-" + std::to_string(counter++)))
          .string();
  const auto start = std::chrono::steady_clock::now();
  const pid_t pid = StartHeadfit(args, prefix, options);
  ProcessResult result = WaitHeadfit(pid, prefix);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

std::vector<std::filesystem::path> FindTemporaryFiles(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> found;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return found;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir, ec)) {
    if (IsTemporaryPath(entry.path())) found.push_back(entry.path());
  }
  return found;
}

std::map<std::string, std::string> HashTree(const std::filesystem::path& dir) {
  std::map<std::string, std::string> hashes;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return hashes;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir, ec)) {
    if (!entry.is_regular_file()) continue;
    hashes[entry.path().lexically_relative(dir).string()] = Sha256OfFile(entry.path());
  }
  return hashes;
}

std::vector<std::string> NonEmptyLines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream stream(text);
  std::string line;
  while (std::getline(stream, line)) {
    if (line.find_first_not_of(" \t\r") != std::string::npos) lines.push_back(line);
  }
  return lines;
}

}  // namespace headfit::testing
