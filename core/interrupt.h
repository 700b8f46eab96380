// Interrupts: SIGINT (Ctrl-C) and SIGTERM stop headfit cleanly.
//
// A signal handler only writes the signal number to a pipe; a watcher thread
// then stops every child process group headfit started (COLMAP, black-box
// model programs: SIGTERM, then SIGKILL after a grace period), deletes the
// temporary files of unfinished atomic writes, prints one line
// "<program>: interrupted by SIGINT; ..." and exits with 128 + signal.
// No stage manifest is touched: an interrupted stage keeps the status
// "running", which no later run trusts, so rerunning the same command
// resumes at that stage. SIGKILL cannot be caught; for it, children are
// started with PR_SET_PDEATHSIG so they die with headfit, and leftover
// temporary files are removed when the stage reruns.
#ifndef HEADFIT_CORE_INTERRUPT_H_
#define HEADFIT_CORE_INTERRUPT_H_

#include <signal.h>
#include <sys/types.h>

#include <filesystem>
#include <string>

namespace headfit {

// Installs the SIGINT/SIGTERM handling (once; later calls only update the
// program name used in the message, e.g. "headfit run").
void InstallInterruptHandlers(const std::string& program_name);

// True once SIGINT or SIGTERM arrived: the process is about to exit.
bool Interrupted();
// When interrupted, blocks until the watcher thread ends the process, so that
// a child stopped by the interrupt is not reported as a failed stage (and no
// "failed" manifest or second message is written). Returns otherwise.
void WaitIfInterrupted();

// Process groups of running children, stopped on an interrupt. Register
// right after fork() (the child makes itself a group leader with
// PrepareChildProcess), unregister after waitpid(); ScopedChildProcessGroup
// below does both.
void RegisterChildProcessGroup(pid_t process_group);
void UnregisterChildProcessGroup(pid_t process_group);

// Files or folders to delete on an interrupt (temporary files of atomic
// writes, scratch folders). Unregister once committed or removed.
void RegisterTemporaryPath(const std::filesystem::path& path);
void UnregisterTemporaryPath(const std::filesystem::path& path);

// Holds SIGINT and SIGTERM back in this thread while alive (or until
// Release()): create it before fork() and release it after the child's
// group is registered, so that a signal arriving meanwhile is neither caught
// by the child's copy of the handler nor missed by the watcher.
class InterruptBlocker {
 public:
  InterruptBlocker();
  ~InterruptBlocker() { Release(); }
  InterruptBlocker(const InterruptBlocker&) = delete;
  InterruptBlocker& operator=(const InterruptBlocker&) = delete;
  void Release();

 private:
  sigset_t previous_;
  bool blocked_ = false;
};

// The parent's side of starting a child, right after fork(): makes the child
// a group leader (the child does so too, in PrepareChildProcess; doing it on
// both sides means it holds whichever runs first), registers its group to be
// stopped on an interrupt and releases `*blocker`. The group is unregistered
// when this object goes out of scope, which must be after waitpid().
class ScopedChildProcessGroup {
 public:
  ScopedChildProcessGroup(pid_t child, InterruptBlocker* blocker);
  ~ScopedChildProcessGroup() { UnregisterChildProcessGroup(child_); }
  ScopedChildProcessGroup(const ScopedChildProcessGroup&) = delete;
  ScopedChildProcessGroup& operator=(const ScopedChildProcessGroup&) = delete;

 private:
  pid_t child_;
};

// To be called in a forked child before exec; async-signal-safe. Puts the
// child in its own process group (so a terminal's Ctrl-C reaches headfit,
// which stops it, instead of racing it), restores default SIGINT/SIGTERM
// dispositions (and unblocks them, see InterruptBlocker) and asks the kernel to SIGKILL the child
// when headfit dies, even by SIGKILL. `parent` is getpid() of headfit taken before fork().
void PrepareChildProcess(pid_t parent);

}  // namespace headfit

#endif  // HEADFIT_CORE_INTERRUPT_H_
