// Interrupt safety (issue 9): `headfit run` killed with SIGINT, SIGTERM or
// SIGKILL while a stage runs, then run again, resumes at that stage and ends
// with the same parameters as an uninterrupted run; nothing it left behind
// (temporary files, COLMAP processes, a half-finished stage) is trusted or
// survives the rerun.
//
// "During stage X" means: WORK_DIR/X/manifest.json was rewritten by this run
// and says "running" (for reconstruct: and COLMAP runs as a child).
//
// Every stage is repeatable with reconstruct.matcher headfit (the default):
// a run interrupted in any stage, reconstruct included, must end with
// bit-identical parameters. COLMAP's own matcher (reconstruct.matcher
// colmap) is not repeatable: between two runs it moved weakly determined
// parameters by up to 0.42 but the fitted mesh by only 0.025 % of the head
// height (RMS), which kColmapRepeatability still bounds for both.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <thread>

#include "core/file_util.h"
#include "core/mesh.h"
#include "core/testing.h"
#include "tests/test_util.h"

namespace headfit {
namespace {

using testing::NonEmptyLines;
using testing::ProcessResult;

const char* SignalName(int signal_number) {
  switch (signal_number) {
    case SIGINT:
      return "SIGINT";
    case SIGTERM:
      return "SIGTERM";
    case SIGKILL:
      return "SIGKILL";
  }
  return "?";
}

std::string ManifestStatus(const fs::path& work, const std::string& stage) {
  try {
    return ReadJsonFile(work / stage / "manifest.json").value("status", "");
  } catch (const std::exception&) {
    return "";  // not there yet
  }
}

// Processes (other than this test) whose command line mentions `text`.
std::vector<std::string> ProcessesMentioning(const std::string& text) {
  std::vector<std::string> found;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string pid = entry.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    if (pid == std::to_string(::getpid())) continue;
    std::ifstream in(entry.path() / "cmdline", std::ios::binary);
    std::string cmdline((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (cmdline.find(text) == std::string::npos) continue;
    if (!testing::ProcessAlive(static_cast<pid_t>(std::stol(pid)))) continue;
    for (char& c : cmdline) c = c == '\0' ? ' ' : c;
    found.push_back(pid + ": " + cmdline.substr(0, 200));
  }
  return found;
}

void ExpectNoProcessesLeft(const fs::path& work) {
  // SIGKILL: the children die by PR_SET_PDEATHSIG, a moment after headfit.
  std::vector<std::string> left;
  for (int i = 0; i < 150; ++i) {
    left = ProcessesMentioning(work.string());
    if (left.empty()) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  for (const auto& process : left) ADD_FAILURE() << "still running: " << process;
}

struct Pipeline {
  fs::path photos;
  std::vector<std::string> options;  // --set ... for every run

  std::vector<std::string> Args(const fs::path& work,
                                const std::vector<std::string>& extra = {}) const {
    std::vector<std::string> args = {"run", photos.string(), "-o", work.string()};
    args.insert(args.end(), options.begin(), options.end());
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }
};

Json FittedParams(const fs::path& work) {
  return ReadJsonFile(work / "fit" / "params.json").value("params", Json());
}

// How far the fitted meshes of two runs that both ran COLMAP may differ:
// RMS vertex distance over the mesh's height (see the top; measured 0.025 %).
constexpr double kColmapRepeatability = 0.002;

double FittedMeshDifference(const fs::path& work_a, const fs::path& work_b) {
  const Mesh a = ReadMesh(work_a / "fit" / "fitted.obj");
  const Mesh b = ReadMesh(work_b / "fit" / "fitted.obj");
  if (a.num_vertices() != b.num_vertices() || a.num_vertices() == 0) return 1.0;
  const double rms = std::sqrt((a.vertices - b.vertices).rowwise().squaredNorm().mean());
  return rms / BoundingBoxSize(a.vertices).maxCoeff();
}

double LargestParameterDifference(const Json& a, const Json& b) {
  double largest = a.size() == b.size() ? 0.0 : 1.0;
  for (auto it = a.begin(); it != a.end(); ++it) {
    if (!b.contains(it.key())) return 1.0;
    largest = std::max(largest, std::abs(it.value().get<double>() - b[it.key()].get<double>()));
  }
  return largest;
}

ProcessResult RunToEnd(const Pipeline& pipeline, const fs::path& work) {
  ProcessResult result = testing::RunHeadfitProcess(pipeline.Args(work));
  EXPECT_EQ(result.exit_code, 0) << result.err;
  return result;
}

ino_t Inode(const fs::path& path) {
  struct stat info {};
  return ::stat(path.c_str(), &info) == 0 ? info.st_ino : 0;
}

// Starts `headfit run`, waits until `stage` runs and sends `signal_number`.
// Returns false (after the run ended) when the run never reached the stage.
bool InterruptDuring(const Pipeline& pipeline, const fs::path& work, const std::string& stage,
                     int signal_number, const std::vector<std::string>& extra,
                     ProcessResult* result) {
  const std::string capture = (work.parent_path() / ("capture-" + stage)).string();
  // A manifest left "running" by the previous kill does not count: this run
  // must have rewritten it (atomic writes give it a new inode).
  const fs::path manifest = work / stage / "manifest.json";
  const ino_t previous_manifest = Inode(manifest);
  const pid_t pid = testing::StartHeadfit(pipeline.Args(work, extra), capture);
  bool signalled = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (std::chrono::steady_clock::now() < deadline) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid) {  // ended before the stage
      *result = ProcessResult();
      result->exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      return false;
    }
    // For reconstruct: once COLMAP runs as a child.
    const bool running = Inode(manifest) != previous_manifest &&
                         ManifestStatus(work, stage) == "running" &&
                         (stage != "reconstruct" ||
                          !ProcessesMentioning((work / "reconstruct" / "colmap").string()).empty());
    if (running) {
      ::kill(pid, signal_number);
      signalled = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  if (!signalled) ::kill(pid, SIGKILL);
  *result = testing::WaitHeadfit(pid, capture);
  return signalled;
}

// What an interrupted run must look like right after it ended.
void ExpectInterrupted(const ProcessResult& result, int signal_number, const fs::path& work,
                       const std::string& stage) {
  SCOPED_TRACE(std::string(SignalName(signal_number)) + " during " + stage);
  if (signal_number == SIGKILL) {
    EXPECT_EQ(result.term_signal, SIGKILL);
  } else {
    // Caught: children stopped, temporary files removed, one line, 128 + n.
    EXPECT_EQ(result.term_signal, 0) << result.err;
    EXPECT_EQ(result.exit_code, 128 + signal_number) << result.err;
    int interrupted_lines = 0;
    for (const auto& line : NonEmptyLines(result.err)) {
      interrupted_lines += line.find("interrupted by") != std::string::npos;
    }
    EXPECT_EQ(interrupted_lines, 1) << result.err;
    EXPECT_NE(
        result.err.find(std::string("headfit run: interrupted by ") + SignalName(signal_number) +
                        "; finished stages are kept, rerun the same command to resume"),
        std::string::npos)
        << result.err;
    for (const auto& leftover : testing::FindTemporaryFiles(work)) {
      ADD_FAILURE() << "temporary file left behind: " << leftover;
    }
    EXPECT_EQ(result.err.find("failed"), std::string::npos) << result.err;
  }
  ExpectNoProcessesLeft(work);
  // The interrupted stage is not trusted (or it just finished).
  const std::string status = ManifestStatus(work, stage);
  EXPECT_TRUE(status == "running" || status == "done") << stage << ": " << status;
}

// The rerun resumes at `stage`: earlier stages are skipped, `stage` reruns.
void ExpectResumedAt(const ProcessResult& result, const std::string& stage,
                     const std::vector<std::string>& earlier_stages) {
  for (const auto& earlier : earlier_stages) {
    EXPECT_NE(result.err.find(earlier + ": up to date, skipped"), std::string::npos)
        << earlier << ":\n"
        << result.err;
  }
  EXPECT_NE(result.err.find(stage + ": running"), std::string::npos) << result.err;
}

void ExpectFinishedCleanly(const fs::path& work) {
  for (const auto& leftover : testing::FindTemporaryFiles(work)) {
    ADD_FAILURE() << "temporary file left behind: " << leftover;
  }
  for (const char* stage : {"ingest", "landmarks", "reconstruct", "calibrate", "fit", "report"}) {
    EXPECT_EQ(ManifestStatus(work, stage), "done") << stage;
  }
}

// Six 400x300 views rendered by `headfit synth`, once per test program.
const fs::path& SmallPhotoSet() {
  static const fs::path* photos = [] {
    auto* dir = new fs::path(testing::MakeProgramTempDir("interrupt-photos") / "photos");
    const auto result = testing::RunHeadfitProcess(
        {"synth", "--model", (testing::SourceDir() / "sample_data" / "model").string(), "-o",
         dir->string(), "--size", "400x300", "--views", "6", "--annotations", "--random", "3",
         "-q"});
    EXPECT_EQ(result.exit_code, 0) << result.err;
    return dir;
  }();
  return *photos;
}

// The small set with options that keep a run short: one COLMAP thread,
// calibrate rigid only; the other stages run as by default.
Pipeline FastPipeline() {
  return {SmallPhotoSet(),
          {"--set", "reconstruct.num_threads=1", "--set", "calibrate.rigid_only=true"}};
}

// reconstruct.matcher headfit (the default): two fresh runs on the same
// photos, at one and at two threads, give bit-identical parameters (COLMAP's
// own matcher gives runs up to 0.03-0.06 apart in single parameters).
TEST(InterruptTest, RepeatableMatcherGivesIdenticalRuns) {
  const fs::path root = testing::MakeTempDir("interrupt-repeatable");
  Json first;
  for (const char* threads : {"1", "2"}) {
    Pipeline pipeline = FastPipeline();
    pipeline.options = {"--set", "reconstruct.matcher=headfit", "--set",
                        std::string("reconstruct.num_threads=") + threads};
    const fs::path work = root / (std::string("work") + threads);
    RunToEnd(pipeline, work);
    const Json params = FittedParams(work);
    ASSERT_FALSE(params.empty());
    if (first.is_null()) {
      first = params;
    } else {
      EXPECT_EQ(params, first) << "largest difference "
                               << LargestParameterDifference(params, first);
    }
    const Json manifest = ReadJsonFile(work / "reconstruct" / "manifest.json");
    EXPECT_EQ(manifest["summary"]["matcher"], "headfit");
    EXPECT_GT(manifest["summary"]["matching"]["verified_pairs"].get<int>(), 0);
  }
}

// Two commands on one workspace: the second is refused while the first
// runs (it would take the first's running stage for an interrupted one and
// both would write COLMAP's database), names the holder, and changes
// nothing; the first ends as if alone.
TEST(InterruptTest, SecondCommandOnABusyWorkspaceIsRefused) {
  const fs::path root = testing::MakeTempDir("interrupt-busy");
  const Pipeline pipeline = FastPipeline();
  const fs::path work = root / "work";
  const std::string capture = (root / "first").string();
  const pid_t first = testing::StartHeadfit(pipeline.Args(work), capture);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  while (std::chrono::steady_clock::now() < deadline &&
         ProcessesMentioning((work / "reconstruct" / "colmap").string()).empty()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_FALSE(ProcessesMentioning((work / "reconstruct" / "colmap").string()).empty())
      << "the first run never reached COLMAP";
  const Json ingest_before = testing::HashTree(work / "ingest");
  for (const std::vector<std::string>& second :
       {pipeline.Args(work), std::vector<std::string>{"fit", work.string()}}) {
    const ProcessResult refused = testing::RunHeadfitProcess(second);
    EXPECT_EQ(refused.exit_code, 1) << refused.err;
    ASSERT_EQ(NonEmptyLines(refused.err).size(), 1u) << refused.err;
    EXPECT_NE(refused.err.find(work.string() + " is in use by pid " + std::to_string(first) +
                               " (`headfit run "),
              std::string::npos)
        << refused.err;
  }
  EXPECT_EQ(testing::HashTree(work / "ingest"), ingest_before);
  EXPECT_EQ(ManifestStatus(work, "reconstruct"), "running");
  const ProcessResult result = testing::WaitHeadfit(first, capture);
  EXPECT_EQ(result.exit_code, 0) << result.err;
  ExpectFinishedCleanly(work);
  // Free again once it ended.
  const ProcessResult after = testing::RunHeadfitProcess(pipeline.Args(work));
  EXPECT_EQ(after.exit_code, 0) << after.err;
}

// The default run's case, on six small synthetic views: each signal once
// during reconstruct (COLMAP running as a child), a rerun to the end, then
// SIGTERM during calibrate and a rerun that must reuse reconstruct.
TEST(InterruptTest, EachSignalDuringReconstructThenResume) {
  const fs::path root = testing::MakeTempDir("interrupt-fast");
  const Pipeline pipeline = FastPipeline();
  const fs::path work = root / "work";
  RunToEnd(pipeline, work);
  fs::create_directories(root / "uninterrupted");
  fs::copy(work / "fit", root / "uninterrupted" / "fit", fs::copy_options::recursive);
  const Json uninterrupted = FittedParams(work);
  ASSERT_FALSE(uninterrupted.empty());

  Json earlier_outputs;
  for (int signal_number : {SIGINT, SIGTERM, SIGKILL}) {
    const std::vector<std::string> extra = signal_number == SIGINT
                                               ? std::vector<std::string>{"--from", "reconstruct"}
                                               : std::vector<std::string>{};
    ProcessResult result;
    ASSERT_TRUE(InterruptDuring(pipeline, work, "reconstruct", signal_number, extra, &result))
        << "the run ended before reconstruct";
    ExpectInterrupted(result, signal_number, work, "reconstruct");
    EXPECT_EQ(ManifestStatus(work, "reconstruct"), "running");
    // The finished stages stay finished and unchanged.
    const Json outputs = {{"ingest", testing::HashTree(work / "ingest")},
                          {"landmarks", testing::HashTree(work / "landmarks")}};
    if (!earlier_outputs.is_null()) {
      EXPECT_EQ(outputs, earlier_outputs);
    }
    earlier_outputs = outputs;
  }
  const ProcessResult resumed = RunToEnd(pipeline, work);
  ExpectResumedAt(resumed, "reconstruct", {"ingest", "landmarks"});
  EXPECT_NE(resumed.err.find("reconstruct: running (the previous run did not finish (running))"),
            std::string::npos)
      << resumed.err;
  ExpectFinishedCleanly(work);
  const Json after_reconstruct = FittedParams(work);
  // reconstruct.matcher headfit: the resumed run is the uninterrupted one.
  EXPECT_EQ(after_reconstruct, uninterrupted)
      << "largest difference " << LargestParameterDifference(after_reconstruct, uninterrupted);
  EXPECT_LE(FittedMeshDifference(work, root / "uninterrupted"), kColmapRepeatability);
  std::printf(
      "resumed after reconstruct: fitted mesh difference %.3g of its height, largest "
      "parameter difference %.3g\n",
      FittedMeshDifference(work, root / "uninterrupted"),
      LargestParameterDifference(after_reconstruct, uninterrupted));

  // Interrupted after reconstruct: its result is reused, the parameters are
  // bit-identical.
  ProcessResult result;
  ASSERT_TRUE(
      InterruptDuring(pipeline, work, "calibrate", SIGTERM, {"--from", "calibrate"}, &result));
  ExpectInterrupted(result, SIGTERM, work, "calibrate");
  const ProcessResult resumed_calibrate = RunToEnd(pipeline, work);
  ExpectResumedAt(resumed_calibrate, "calibrate", {"ingest", "landmarks", "reconstruct"});
  ExpectFinishedCleanly(work);
  EXPECT_EQ(FittedParams(work), after_reconstruct);
}

// Every stage x every signal on the shipped 12-photo sample set with the
// default settings (except one COLMAP thread, which makes its SfM steadier).
TEST(InterruptSlowTest, EveryStageEverySignal) {
  const fs::path root = testing::MakeTempDir("interrupt-slow");
  const fs::path photos = root / "photos";
  fs::copy(testing::SourceDir() / "sample_data" / "photos", photos, fs::copy_options::recursive);
  const Pipeline pipeline{photos, {"--set", "reconstruct.num_threads=1"}};
  const fs::path work = root / "work";
  RunToEnd(pipeline, work);
  RunToEnd(pipeline, root / "uninterrupted-2");
  const Json uninterrupted = FittedParams(work);
  ASSERT_FALSE(uninterrupted.empty());
  const double spread = FittedMeshDifference(work, root / "uninterrupted-2");
  std::printf(
      "two uninterrupted runs: fitted mesh difference %.3g of its height, largest "
      "parameter difference %.3g\n",
      spread, LargestParameterDifference(FittedParams(root / "uninterrupted-2"), uninterrupted));
  EXPECT_LE(spread, kColmapRepeatability) << "COLMAP is less repeatable than assumed";

  const std::vector<std::string> stages = {"ingest",    "landmarks", "reconstruct",
                                           "calibrate", "fit",       "report"};
  for (size_t s = 0; s < stages.size(); ++s) {
    const std::string& stage = stages[s];
    const Json before = FittedParams(work);
    fs::remove_all(root / "before");
    fs::create_directories(root / "before");
    fs::copy(work / "fit", root / "before" / "fit", fs::copy_options::recursive);
    for (int signal_number : {SIGINT, SIGTERM, SIGKILL}) {
      SCOPED_TRACE(std::string(SignalName(signal_number)) + " during " + stage);
      // The first kill of a stage forces it (it was done); the next ones
      // find it "running" and resume it.
      const std::vector<std::string> extra = signal_number == SIGINT
                                                 ? std::vector<std::string>{"--from", stage}
                                                 : std::vector<std::string>{};
      ProcessResult result;
      if (!InterruptDuring(pipeline, work, stage, signal_number, extra, &result)) {
        ADD_FAILURE() << "the run ended before " << stage << " started";
        continue;
      }
      ExpectInterrupted(result, signal_number, work, stage);
      for (size_t e = 0; e < s; ++e) EXPECT_EQ(ManifestStatus(work, stages[e]), "done");
    }
    const ProcessResult resumed = RunToEnd(pipeline, work);
    ExpectResumedAt(resumed, stage, {stages.begin(), stages.begin() + s});
    ExpectFinishedCleanly(work);
    const Json after = FittedParams(work);
    const double mesh_difference = FittedMeshDifference(work, root / "before");
    std::printf(
        "[%s] resumed in %.1f s, fitted mesh difference %.3g, largest parameter "
        "difference %.3g\n",
        stage.c_str(), resumed.seconds, mesh_difference, LargestParameterDifference(after, before));
    EXPECT_LE(mesh_difference, kColmapRepeatability);
    if (stage == "reconstruct") {
      EXPECT_EQ(after, before) << "after interrupting reconstruct";
    } else {
      // ingest and landmarks redo identical outputs, so reconstruct and
      // later stages are up to date and skipped; later stages reuse it.
      EXPECT_EQ(after, before) << "after interrupting " << stage;
      if (s < 2) {
        EXPECT_NE(resumed.err.find("reconstruct: up to date, skipped"), std::string::npos)
            << resumed.err;
      }
    }
  }
}

}  // namespace
}  // namespace headfit
