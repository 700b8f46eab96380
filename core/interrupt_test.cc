#include "core/interrupt.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

bool Alive(pid_t pid) {
  if (::kill(pid, 0) != 0) return false;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  std::getline(stat, line);
  const size_t paren = line.rfind(')');
  return paren == std::string::npos || line.size() < paren + 3 || line[paren + 2] != 'Z';
}

bool GoneWithin(pid_t pid, std::chrono::milliseconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (Alive(pid)) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

// In a forked process: an unfinished atomic write and a `sleep` child, then
// `signal_number` to itself. The parent checks what the handler did.
struct Outcome {
  int status = 0;
  std::string err;
  pid_t grandchild = 0;
};

Outcome RunInterruptedProcess(const fs::path& dir, int signal_number) {
  int err_pipe[2];
  EXPECT_EQ(::pipe(err_pipe), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(err_pipe[1], STDERR_FILENO);
    ::close(err_pipe[0]);
    if (signal_number != SIGKILL) InstallInterruptHandlers("headfit unit");
    AtomicFile file(dir / "out.json");
    std::ofstream(file.temp_path()) << "{\"half\": ";
    const pid_t self = ::getpid();
    InterruptBlocker blocker;
    const pid_t sleeper = ::fork();
    if (sleeper == 0) {
      PrepareChildProcess(self);
      ::execl("/bin/sleep", "sleep", "60", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::setpgid(sleeper, sleeper);
    RegisterChildProcessGroup(sleeper);
    blocker.Release();
    std::ofstream(dir / "sleeper.pid") << sleeper;
    ::kill(self, signal_number);
    // Like headfit's stages, wait for the child (which reaps it when the
    // handler stops it), then for the handler to end the process.
    int status = 0;
    ::waitpid(sleeper, &status, 0);
    WaitIfInterrupted();
    ::_exit(99);  // not reached when the handler works
  }
  ::close(err_pipe[1]);
  Outcome outcome;
  char buffer[512];
  ssize_t n = 0;
  while ((n = ::read(err_pipe[0], buffer, sizeof(buffer))) > 0) outcome.err.append(buffer, n);
  ::close(err_pipe[0]);
  ::waitpid(pid, &outcome.status, 0);
  outcome.grandchild = std::stoi(ReadFileToString(dir / "sleeper.pid"));
  return outcome;
}

TEST(InterruptHandlerTest, SigtermStopsChildrenRemovesTemporariesAndExits143) {
  const fs::path dir = testing::MakeTempDir("interrupt-term");
  const Outcome outcome = RunInterruptedProcess(dir, SIGTERM);
  ASSERT_TRUE(WIFEXITED(outcome.status));
  EXPECT_EQ(WEXITSTATUS(outcome.status), 128 + SIGTERM);
  EXPECT_EQ(outcome.err,
            "headfit unit: interrupted by SIGTERM; finished stages are kept, rerun the same "
            "command to resume\n");
  for (const auto& entry : fs::directory_iterator(dir)) {
    EXPECT_FALSE(IsTemporaryPath(entry.path())) << entry.path();
  }
  EXPECT_FALSE(fs::exists(dir / "out.json"));
  EXPECT_TRUE(GoneWithin(outcome.grandchild, std::chrono::milliseconds(3000)));
}

TEST(InterruptHandlerTest, SigintExits130) {
  const fs::path dir = testing::MakeTempDir("interrupt-int");
  const Outcome outcome = RunInterruptedProcess(dir, SIGINT);
  ASSERT_TRUE(WIFEXITED(outcome.status));
  EXPECT_EQ(WEXITSTATUS(outcome.status), 128 + SIGINT);
  EXPECT_NE(outcome.err.find("interrupted by SIGINT"), std::string::npos) << outcome.err;
  EXPECT_TRUE(GoneWithin(outcome.grandchild, std::chrono::milliseconds(3000)));
}

TEST(InterruptHandlerTest, ChildrenDieWithAKilledParent) {
  // SIGKILL cannot be handled: PR_SET_PDEATHSIG takes the child along.
  const fs::path dir = testing::MakeTempDir("interrupt-kill");
  const Outcome outcome = RunInterruptedProcess(dir, SIGKILL);
  ASSERT_TRUE(WIFSIGNALED(outcome.status));
  EXPECT_EQ(WTERMSIG(outcome.status), SIGKILL);
  EXPECT_TRUE(GoneWithin(outcome.grandchild, std::chrono::milliseconds(3000)));
}

}  // namespace
}  // namespace headfit
