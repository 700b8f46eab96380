#include "tests/test_util.h"

#include <sys/wait.h>

#include <array>
#include <cstdio>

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

}  // namespace headfit::testing
