#include "pipeline/workspace.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <chrono>
#include <ctime>
#include <map>

#include "core/data_dir.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "core/log.h"

namespace headfit {
namespace {

constexpr const char* kManifestFormat = "headfit-manifest/1";
constexpr const char* kWorkspaceFormat = "headfit-workspace/1";

std::string UtcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buffer;
}

// Paths inside the workspace are stored relative to it, so a workspace can be
// moved; others are stored absolute.
std::string StoredPath(const fs::path& work_dir, const fs::path& path) {
  const fs::path absolute = fs::absolute(path).lexically_normal();
  const fs::path root = fs::absolute(work_dir).lexically_normal();
  const fs::path relative = absolute.lexically_relative(root);
  if (!relative.empty() && *relative.begin() != "..") return relative.string();
  return absolute.string();
}

fs::path ResolveStoredPath(const fs::path& work_dir, const std::string& stored) {
  const fs::path path(stored);
  return path.is_absolute() ? path : work_dir / path;
}

fs::path ManifestPath(const fs::path& work_dir, const std::string& stage) {
  return work_dir / stage / "manifest.json";
}

// Whether a stage gives bit-identical outputs for identical inputs, and why
// not: for the manifest, so that a user comparing two runs knows where a
// difference may come from without a change.
Json StageRepeatability(const std::string& stage, const Config& config) {
  if (stage == "reconstruct" && config.GetString("reconstruct.matcher") == "colmap") {
    return {{"repeatable", false},
            {"why", "reconstruct.matcher colmap: COLMAP 3.8's CPU feature matching differs run "
                    "to run (its raw matches, even with one thread)"}};
  }
  return {{"repeatable", true}};
}

// When the disk holding WORK_DIR is (nearly) full, what to tell the user
// beside the error, which names only the file that could not be written
// (or, from COLMAP, SQLite's "database or disk is full"); "" otherwise.
std::string DiskFullNote(const fs::path& work_dir, const std::string& error) {
  struct statvfs info {};
  if (::statvfs(work_dir.c_str(), &info) != 0) return "";
  const unsigned long long free_bytes =
      static_cast<unsigned long long>(info.f_bavail) * info.f_frsize;
  constexpr unsigned long long kNearlyFull = 8ULL << 20;
  const bool says_full = error.find("No space left") != std::string::npos ||
                         error.find("database or disk is full") != std::string::npos;
  if (free_bytes >= kNearlyFull && !says_full) return "";
  return "the disk holding " + work_dir.string() + " is full (" +
         std::to_string(free_bytes >> 10) +
         " KiB free): free some space and run the same command again to resume";
}

}  // namespace

void RemoveLeftoverTemporaries(const fs::path& dir, bool recursive) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return;
  std::vector<fs::path> leftovers;
  if (recursive) {
    for (const auto& entry : fs::recursive_directory_iterator(dir, ec)) {
      if (IsTemporaryPath(entry.path())) leftovers.push_back(entry.path());
    }
  } else {
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      if (IsTemporaryPath(entry.path())) leftovers.push_back(entry.path());
    }
  }
  for (const auto& path : leftovers) fs::remove_all(path, ec);
}

const std::vector<std::string>& StageNames() {
  static const std::vector<std::string> kNames = {"ingest",    "landmarks", "reconstruct",
                                                  "calibrate", "fit",       "report"};
  return kNames;
}

bool IsStageName(const std::string& name) {
  const auto& names = StageNames();
  return std::find(names.begin(), names.end(), name) != names.end();
}

StageFunction StageFunctionFor(const std::string& stage) {
  static const std::map<std::string, StageFunction> kTable = {{"ingest", &RunIngestStage},
                                                              {"landmarks", &RunLandmarksStage},
                                                              {"reconstruct", &RunReconstructStage},
                                                              {"calibrate", &RunCalibrateStage},
                                                              {"fit", &RunFitStage},
                                                              {"report", &RunReportStage}};
  const auto it = kTable.find(stage);
  if (it == kTable.end()) throw InputError("unknown stage '" + stage + "'");
  return it->second;
}

void WriteWorkspaceInfo(const fs::path& work_dir, const WorkspaceInfo& info) {
  Json json = {{"format", kWorkspaceFormat},
               {"headfit_version", HEADFIT_VERSION},
               {"photos_dir", fs::absolute(info.photos_dir).lexically_normal().string()},
               {"model", fs::absolute(info.model_path).lexically_normal().string()}};
  fs::create_directories(work_dir);
  WriteJsonFile(work_dir / "workspace.json", json);
}

WorkspaceInfo ReadWorkspaceInfo(const fs::path& work_dir) {
  const fs::path path = work_dir / "workspace.json";
  if (!fs::exists(path)) {
    throw InputError(work_dir.string() +
                     ": not a headfit workspace (no workspace.json); create one with "
                     "`headfit run PHOTOS_DIR -o " +
                     work_dir.string() + "`");
  }
  const Json json = ReadJsonFile(path);
  if (!json.is_object() || json.value("format", "") != kWorkspaceFormat ||
      !json.contains("photos_dir") || !json["photos_dir"].is_string() || !json.contains("model") ||
      !json["model"].is_string()) {
    throw InputError(path.string() + ": not a " + std::string(kWorkspaceFormat) + " file");
  }
  return {json["photos_dir"].get<std::string>(), json["model"].get<std::string>()};
}

Json StageOptions(const Config& config, const std::string& stage) {
  return {{stage, config.Section(stage)}, {"model", config.Section("model")}};
}

std::string WhyStale(const fs::path& work_dir, const std::string& stage, const Config& config) {
  const fs::path manifest_path = ManifestPath(work_dir, stage);
  if (!fs::exists(manifest_path)) return "no previous result";
  Json manifest;
  try {
    manifest = ReadJsonFile(manifest_path);
  } catch (const InputError&) {
    return "its manifest is unreadable";
  }
  if (manifest.value("format", "") != kManifestFormat) return "manifest of another format";
  if (manifest.value("status", "") != "done") {
    return "the previous run did not finish (" + manifest.value("status", "?") + ")";
  }
  if (manifest.value("headfit_version", "") != HEADFIT_VERSION) return "headfit changed";
  if (manifest.value("options", Json()) != StageOptions(config, stage)) {
    return "options changed";
  }
  if (!manifest.contains("inputs") || !manifest["inputs"].is_array()) return "no inputs";
  for (const Json& input : manifest["inputs"]) {
    const fs::path path = ResolveStoredPath(work_dir, input.value("path", ""));
    if (!fs::exists(path)) return "input " + path.string() + " is gone";
    if (Sha256OfFile(path) != input.value("sha256", "")) {
      return "input " + path.string() + " changed";
    }
  }
  if (stage == "ingest") {
    // New or removed photos are not among the recorded inputs.
    const WorkspaceInfo info = ReadWorkspaceInfo(work_dir);
    if (manifest.value("summary", Json::object()).value("listing_sha256", "") !=
        PhotoListingHash(info.photos_dir)) {
      return "the photo folder changed";
    }
  }
  return "";
}

StageOutcome RunStage(const fs::path& work_dir, const std::string& stage, const Config& config,
                      bool force) {
  StageOutcome outcome;
  outcome.stage = stage;
  const std::string why = WhyStale(work_dir, stage, config);
  if (!force && why.empty()) {
    LogInfo(stage + ": up to date, skipped");
    outcome.skipped = true;
    const Json manifest = ReadJsonFile(ManifestPath(work_dir, stage));
    outcome.summary = manifest.value("summary", Json::object());
    outcome.duration_s = manifest.value("duration_s", 0.0);
    return outcome;
  }
  LogInfo(stage + ": running (" + (force && why.empty() ? "forced" : why) + ")");

  const WorkspaceInfo info = ReadWorkspaceInfo(work_dir);
  StageContext context;
  context.stage = stage;
  context.work_dir = work_dir;
  context.stage_dir = work_dir / stage;
  context.photos_dir = info.photos_dir;
  context.model_path = info.model_path;
  context.config = &config;

  fs::create_directories(context.stage_dir);
  RemoveLeftoverTemporaries(context.stage_dir, /*recursive=*/true);
  Json manifest = {{"format", kManifestFormat},
                   {"headfit_version", HEADFIT_VERSION},
                   {"stage", stage},
                   {"status", "running"},
                   {"options", StageOptions(config, stage)},
                   {"repeatability", StageRepeatability(stage, config)},
                   {"inputs", Json::array()},
                   {"started", UtcNow()}};
  // Written before the stage starts: a killed stage leaves "running", which
  // no later run trusts.
  WriteJsonFile(ManifestPath(work_dir, stage), manifest);

  const auto start = std::chrono::steady_clock::now();
  const auto finish_manifest = [&](const std::string& status) {
    outcome.duration_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    Json inputs = Json::array();
    std::vector<fs::path> unique_inputs = context.inputs;
    std::sort(unique_inputs.begin(), unique_inputs.end());
    unique_inputs.erase(std::unique(unique_inputs.begin(), unique_inputs.end()),
                        unique_inputs.end());
    for (const fs::path& input : unique_inputs) {
      std::error_code ec;
      if (!fs::is_regular_file(input, ec)) continue;
      inputs.push_back({{"path", StoredPath(work_dir, input)}, {"sha256", Sha256OfFile(input)}});
    }
    manifest["inputs"] = inputs;
    manifest["status"] = status;
    manifest["finished"] = UtcNow();
    manifest["duration_s"] = outcome.duration_s;
    manifest["summary"] = context.summary;
  };

  {
    std::error_code ec;
    fs::remove(context.stage_dir / "log.txt", ec);
    ScopedLogFile log_file(context.stage_dir / "log.txt");
    try {
      StageFunctionFor(stage)(context);
    } catch (const std::exception& e) {
      WaitIfInterrupted();  // an interrupt is not a failure: the manifest stays "running"
      const std::string full = DiskFullNote(work_dir, e.what());
      finish_manifest("failed");
      manifest["error"] = full.empty() ? std::string(e.what()) : e.what() + ("; " + full);
      try {
        WriteJsonFile(ManifestPath(work_dir, stage), manifest);
      } catch (const std::exception&) {
        // A full disk: the manifest stays "running", which no later run trusts.
      }
      if (!full.empty()) throw StageError(manifest["error"].get<std::string>());
      throw;
    }
    finish_manifest("done");
    WriteJsonFile(ManifestPath(work_dir, stage), manifest);
  }
  char seconds[32];
  std::snprintf(seconds, sizeof(seconds), "%.2f", outcome.duration_s);
  LogInfo(stage + ": done in " + seconds + " s");
  outcome.summary = context.summary;
  return outcome;
}

fs::path EffectiveConfigPath(const fs::path& work_dir) { return work_dir / "config.yaml"; }

fs::path DefaultModelPath() { return FindDataFile("sample_data/model"); }

WorkspaceLock::WorkspaceLock(const fs::path& work_dir, const std::string& command) {
  std::error_code ec;
  fs::create_directories(work_dir, ec);
  if (ec) {
    throw InputError(work_dir.string() + ": cannot create the output folder: " + ec.message() +
                     " (choose a folder you can write to with -o)");
  }
  const fs::path path = work_dir / ".lock";
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT, 0644);
  if (fd_ < 0) {
    throw InputError(work_dir.string() + ": cannot create " + path.string() + ": " +
                     std::strerror(errno) + " (is the output folder writable?)");
  }
  const auto read_holder = [this] {
    std::string holder;
    char buffer[512];
    const ssize_t n = ::pread(fd_, buffer, sizeof(buffer) - 1, 0);
    if (n > 0) holder.assign(buffer, static_cast<size_t>(n));
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    return holder;
  };
  // A killed command's COLMAP processes end a moment after it (they hold the
  // lock until then): wait for them a little when the named holder is gone.
  for (int attempt = 0; ::flock(fd_, LOCK_EX | LOCK_NB) != 0; ++attempt) {
    const int error = errno;
    const std::string holder = read_holder();
    const long pid = holder.rfind("pid ", 0) == 0 ? std::atol(holder.c_str() + 4) : 0;
    const bool holder_gone = pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH;
    if (error == EWOULDBLOCK && holder_gone && attempt < 50) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    ::close(fd_);
    fd_ = -1;
    if (error != EWOULDBLOCK) {
      throw InputError(path.string() + ": cannot lock the workspace: " + std::strerror(error));
    }
    throw InputError(work_dir.string() + " is in use by " +
                     (holder.empty() ? std::string("another headfit process") : holder) +
                     (holder_gone ? " (ended; a process it started still runs)" : "") +
                     "; wait for it to finish, or use another output folder");
  }
  const std::string text = "pid " + std::to_string(::getpid()) + " (`headfit " + command +
                           "`, since " + UtcNow() + ")\n";
  // Best effort: the lock itself is the flock, the text only names its holder.
  if (::ftruncate(fd_, 0) == 0) {
    [[maybe_unused]] const ssize_t written = ::pwrite(fd_, text.data(), text.size(), 0);
  }
}

WorkspaceLock::~WorkspaceLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock
}

}  // namespace headfit
