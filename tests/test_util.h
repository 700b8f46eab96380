// Running the headfit executable from end-to-end tests.
#ifndef HEADFIT_TESTS_TEST_UTIL_H_
#define HEADFIT_TESTS_TEST_UTIL_H_

#include <string>

namespace headfit::testing {

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

// Runs `headfit <arguments>` through the shell (arguments are shell-quoted by
// the caller) and captures its output.
CommandResult RunHeadfit(const std::string& arguments);

}  // namespace headfit::testing

#endif  // HEADFIT_TESTS_TEST_UTIL_H_
