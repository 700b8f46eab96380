#include "core/interrupt.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

bool GoneWithin(pid_t pid, std::chrono::milliseconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (testing::ProcessAlive(pid)) {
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
    const ScopedChildProcessGroup sleeper_group(sleeper, &blocker);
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

// Whether SIGINT is held back in this thread.
bool SigintBlocked() {
  sigset_t mask;
  sigemptyset(&mask);
  pthread_sigmask(SIG_BLOCK, nullptr, &mask);
  return sigismember(&mask, SIGINT) == 1;
}

TEST(ScopedChildProcessGroupTest, MakesTheChildAGroupLeaderAndReleasesTheBlocker) {
  InterruptBlocker blocker;
  ASSERT_TRUE(SigintBlocked());
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // No PrepareChildProcess: only the parent's side may make it a leader.
    while (true) ::pause();
  }
  EXPECT_NE(::getpgid(child), child);
  {
    const ScopedChildProcessGroup group(child, &blocker);
    EXPECT_EQ(::getpgid(child), child);
    EXPECT_FALSE(SigintBlocked());
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
}

// A `sleep` child that, unlike one set up by PrepareChildProcess, does not
// die with its parent: only the interrupt handler can stop it.
pid_t StartIndependentSleeper() {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setpgid(0, 0);  // before exec, after which the parent may no longer
    struct sigaction action {};
    action.sa_handler = SIG_DFL;
    sigemptyset(&action.sa_mask);
    sigaction(SIGTERM, &action, nullptr);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    ::execl("/bin/sleep", "sleep", "60", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

TEST(ScopedChildProcessGroupTest, AnInterruptStopsOnlyTheGroupsStillInScope) {
  const fs::path dir = testing::MakeTempDir("interrupt-scope");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int null_fd = ::open("/dev/null", O_WRONLY);
    ::dup2(null_fd, STDERR_FILENO);  // the handler's message is tested above
    InstallInterruptHandlers("headfit unit");
    pid_t finished = 0;
    {
      InterruptBlocker blocker;
      finished = StartIndependentSleeper();
      const ScopedChildProcessGroup group(finished, &blocker);
    }  // as after waitpid(): no longer headfit's to stop
    InterruptBlocker blocker;
    const pid_t running = StartIndependentSleeper();
    const ScopedChildProcessGroup group(running, &blocker);
    std::ofstream(dir / "pids") << finished << " " << running;
    ::kill(::getpid(), SIGTERM);
    int status = 0;
    ::waitpid(running, &status, 0);
    WaitIfInterrupted();
    ::_exit(99);  // not reached when the handler works
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  std::istringstream pids(ReadFileToString(dir / "pids"));
  pid_t finished = 0, running = 0;
  pids >> finished >> running;
  ASSERT_GT(finished, 0);
  ASSERT_GT(running, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 128 + SIGTERM);
  EXPECT_TRUE(GoneWithin(running, std::chrono::milliseconds(3000)));
  EXPECT_TRUE(testing::ProcessAlive(finished)) << "an unregistered group was stopped";
  ::kill(finished, SIGKILL);
  ::kill(running, SIGKILL);  // when the test failed
}

}  // namespace
}  // namespace headfit
