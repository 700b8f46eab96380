// The stage workspace: WORK_DIR/<stage>/ holds a stage's outputs, its log
// (log.txt) and manifest.json, written last:
//
//   {"format": "headfit-manifest/1", "headfit_version": ..., "stage": ...,
//    "status": "running" | "done" | "failed", "options": {...},
//    "repeatability": {"repeatable": bool, "why": ...},
//    "inputs": [{"path": ..., "sha256": ...}], "started": ..., "finished": ...,
//    "duration_s": ..., "summary": {...}, "error": ...}
//
// A stage is up to date (and `run` skips it) when its manifest says "done"
// with the same headfit version, the same options, and every input file
// still has the recorded hash — like make with dependency files. Upstream
// outputs are inputs, so a change anywhere reruns everything after it.
#ifndef HEADFIT_PIPELINE_WORKSPACE_H_
#define HEADFIT_PIPELINE_WORKSPACE_H_

#include <filesystem>
#include <string>
#include <vector>

#include "core/config.h"
#include "core/file_util.h"
#include "pipeline/stage.h"

namespace headfit {

// The stages in pipeline order.
const std::vector<std::string>& StageNames();
bool IsStageName(const std::string& name);
using StageFunction = void (*)(StageContext&);
StageFunction StageFunctionFor(const std::string& stage);

// WORK_DIR/workspace.json: where the photos and the model are.
struct WorkspaceInfo {
  std::filesystem::path photos_dir;
  std::filesystem::path model_path;
};
void WriteWorkspaceInfo(const std::filesystem::path& work_dir, const WorkspaceInfo& info);
// Throws InputError if WORK_DIR is not a headfit workspace.
WorkspaceInfo ReadWorkspaceInfo(const std::filesystem::path& work_dir);

// The options a stage's result depends on: its own config section and the
// model section.
Json StageOptions(const Config& config, const std::string& stage);

// Why a stage must run, or "" when it is up to date.
std::string WhyStale(const std::filesystem::path& work_dir, const std::string& stage,
                     const Config& config);

struct StageOutcome {
  std::string stage;
  bool skipped = false;
  double duration_s = 0.0;
  Json summary;
};

// Runs one stage (or skips it when up to date and !force): manifest
// "running", the stage, then manifest "done" (or "failed" and rethrow).
StageOutcome RunStage(const std::filesystem::path& work_dir, const std::string& stage,
                      const Config& config, bool force);

// A hash of the names and sizes of the image files in PHOTOS_DIR (so that an
// added or removed photo makes `ingest` stale).
std::string PhotoListingHash(const std::filesystem::path& photos_dir);

// The image files of PHOTOS_DIR that ingest reads, sorted by name.
std::vector<std::filesystem::path> ListPhotoFiles(const std::filesystem::path& photos_dir);

// Deletes the temporary files of atomic writes (core/file_util.h) that a
// killed headfit left in `dir` (and below it, if `recursive`). A stage's
// folder is cleaned before the stage reruns, WORK_DIR before each command.
void RemoveLeftoverTemporaries(const std::filesystem::path& dir, bool recursive);

// An exclusive hold on WORK_DIR for one command that writes into it: a
// flock(2) on WORK_DIR/.lock, which the kernel releases when the process
// ends however it ends (no stale lock after a kill), and which COLMAP's
// processes inherit, so that a workspace stays held while one of them still
// writes its database. The file names the holder (pid, command, start), so
// that a second command can say who holds it. Throws InputError
// "WORK_DIR is in use by ..." when another process holds it.
class WorkspaceLock {
 public:
  WorkspaceLock(const std::filesystem::path& work_dir, const std::string& command);
  ~WorkspaceLock();
  WorkspaceLock(const WorkspaceLock&) = delete;
  WorkspaceLock& operator=(const WorkspaceLock&) = delete;

 private:
  int fd_ = -1;
};

// The saved effective configuration, WORK_DIR/config.yaml.
std::filesystem::path EffectiveConfigPath(const std::filesystem::path& work_dir);

// The model used when none is given: the shipped sample model.
std::filesystem::path DefaultModelPath();

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_WORKSPACE_H_
