#include "core/interrupt.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

namespace headfit {
namespace {

// How long children get to exit after SIGTERM before they are SIGKILLed.
constexpr auto kChildGracePeriod = std::chrono::milliseconds(1500);

int g_pipe[2] = {-1, -1};
// The console's stderr, kept apart in case a stage redirects fd 2 for a while.
int g_stderr = STDERR_FILENO;
std::atomic<int> g_signal_count{0};

struct Registry {
  std::mutex mutex;
  std::string program = "headfit";
  std::set<pid_t> groups;
  std::set<std::filesystem::path> paths;
};

// Never destroyed: the watcher thread may use it while the process exits.
Registry& GetRegistry() {
  static Registry* registry = new Registry;
  return *registry;
}

const char* SignalName(int signal_number) {
  if (signal_number == SIGINT) return "SIGINT";
  if (signal_number == SIGTERM) return "SIGTERM";
  return "a signal";
}

void OnSignal(int signal_number) {
  // A second Ctrl-C while the first is being handled: stop at once.
  if (g_signal_count.fetch_add(1) > 0) _exit(128 + signal_number);
  const int saved_errno = errno;
  const unsigned char byte = static_cast<unsigned char>(signal_number);
  (void)!write(g_pipe[1], &byte, 1);
  errno = saved_errno;
}

bool GroupExists(pid_t group) { return kill(-group, 0) == 0 || errno != ESRCH; }

void StopChildren(const std::vector<pid_t>& groups) {
  for (pid_t group : groups) kill(-group, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + kChildGracePeriod;
  while (std::chrono::steady_clock::now() < deadline) {
    bool any = false;
    for (pid_t group : groups) any = any || GroupExists(group);
    if (!any) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (pid_t group : groups) kill(-group, SIGKILL);
}

void WatchForSignals() {
  unsigned char byte = 0;
  while (true) {
    const ssize_t n = read(g_pipe[0], &byte, 1);
    if (n == 1) break;
    if (n < 0 && errno == EINTR) continue;
    return;
  }
  const int signal_number = byte;
  Registry& registry = GetRegistry();
  std::vector<pid_t> groups;
  std::vector<std::filesystem::path> paths;
  std::string program;
  {
    std::lock_guard<std::mutex> lock(registry.mutex);
    groups.assign(registry.groups.begin(), registry.groups.end());
    program = registry.program;
  }
  StopChildren(groups);
  {
    // Taken after the children stopped: files they were being fed are done.
    std::lock_guard<std::mutex> lock(registry.mutex);
    paths.assign(registry.paths.begin(), registry.paths.end());
  }
  for (const auto& path : paths) {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  const std::string message = program + ": interrupted by " + SignalName(signal_number) +
                              "; finished stages are kept, rerun the same command to resume\n";
  (void)!write(g_stderr, message.data(), message.size());
  _exit(128 + signal_number);
}

}  // namespace

void InstallInterruptHandlers(const std::string& program_name) {
  {
    std::lock_guard<std::mutex> lock(GetRegistry().mutex);
    GetRegistry().program = program_name;
  }
  static std::once_flag once;
  std::call_once(once, [] {
    if (pipe2(g_pipe, O_CLOEXEC) != 0) return;  // no handling; default signals
    const int console = fcntl(STDERR_FILENO, F_DUPFD_CLOEXEC, 3);
    if (console >= 0) g_stderr = console;
    std::thread(WatchForSignals).detach();
    struct sigaction action {};
    action.sa_handler = OnSignal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    sigaction(SIGINT, &action, nullptr);
    sigaction(SIGTERM, &action, nullptr);
  });
}

bool Interrupted() { return g_signal_count.load() > 0; }

void WaitIfInterrupted() {
  if (!Interrupted()) return;
  while (true) std::this_thread::sleep_for(std::chrono::seconds(1));
}

void RegisterChildProcessGroup(pid_t process_group) {
  std::lock_guard<std::mutex> lock(GetRegistry().mutex);
  GetRegistry().groups.insert(process_group);
}

void UnregisterChildProcessGroup(pid_t process_group) {
  std::lock_guard<std::mutex> lock(GetRegistry().mutex);
  GetRegistry().groups.erase(process_group);
}

void RegisterTemporaryPath(const std::filesystem::path& path) {
  std::lock_guard<std::mutex> lock(GetRegistry().mutex);
  GetRegistry().paths.insert(path);
}

void UnregisterTemporaryPath(const std::filesystem::path& path) {
  std::lock_guard<std::mutex> lock(GetRegistry().mutex);
  GetRegistry().paths.erase(path);
}

InterruptBlocker::InterruptBlocker() {
  sigset_t block;
  sigemptyset(&block);
  sigaddset(&block, SIGINT);
  sigaddset(&block, SIGTERM);
  blocked_ = pthread_sigmask(SIG_BLOCK, &block, &previous_) == 0;
}

void InterruptBlocker::Release() {
  if (blocked_) pthread_sigmask(SIG_SETMASK, &previous_, nullptr);
  blocked_ = false;
}

ScopedChildProcessGroup::ScopedChildProcessGroup(pid_t child, InterruptBlocker* blocker)
    : child_(child) {
  setpgid(child, child);
  RegisterChildProcessGroup(child);
  blocker->Release();
}

void PrepareChildProcess(pid_t parent) {
  setpgid(0, 0);
  struct sigaction action {};
  action.sa_handler = SIG_DFL;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  sigset_t none;
  sigemptyset(&none);
  sigprocmask(SIG_SETMASK, &none, nullptr);
  // In its own process group the child may not read the terminal.
  const int null_fd = open("/dev/null", O_RDONLY);
  if (null_fd >= 0) {
    dup2(null_fd, STDIN_FILENO);
    if (null_fd != STDIN_FILENO) close(null_fd);
  }
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (getppid() != parent) _exit(127);  // headfit died before prctl took effect
}

}  // namespace headfit
