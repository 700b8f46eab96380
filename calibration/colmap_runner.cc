#include "calibration/colmap_runner.h"

#include <fcntl.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <iterator>
#include <memory>
#include <optional>
#include <regex>
#include <sstream>

#include "core/error.h"
#include "core/interrupt.h"
#include "core/log.h"

namespace headfit {

namespace {

bool IsExecutable(const std::filesystem::path& path) {
  return std::filesystem::is_regular_file(path) && ::access(path.c_str(), X_OK) == 0;
}

// COLMAP's camera model ids (src/base/camera_models.h).
int ColmapModelId(const std::string& model) {
  if (model == "SIMPLE_PINHOLE") return 0;
  if (model == "PINHOLE") return 1;
  if (model == "SIMPLE_RADIAL") return 2;
  if (model == "RADIAL") return 3;
  if (model == "OPENCV") return 4;
  throw InputError("COLMAP camera model '" + model + "' is not supported");
}

// The one adapter of COLMAP's database: every read and write below goes
// through it. It knows the schema of COLMAP 3.6 to 3.8 (Debian 12 ships 3.8,
// which writes PRAGMA user_version 3800): images with their prior_q/prior_t
// columns, two_view_geometries with F, E, H, qvec and tvec. COLMAP 3.9
// (user_version 3900) moved the priors to a table of their own, so a newer
// database is refused by name instead of half-read. 0 = a database written
// without a version (older COLMAP, or by hand in the tests).
constexpr int kNewestColmapSchema = 3899;

struct Database {
  explicit Database(const std::filesystem::path& path, bool write) : path_(path) {
    const int flags = write ? SQLITE_OPEN_READWRITE : SQLITE_OPEN_READONLY;
    if (sqlite3_open_v2(path.c_str(), &db_, flags, nullptr) != SQLITE_OK) {
      const std::string message = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw StageError("cannot open COLMAP database " + path.string() + ": " + message);
    }
    const int version = UserVersion();
    if (version > kNewestColmapSchema) {
      sqlite3_close(db_);
      db_ = nullptr;
      throw StageError("COLMAP database " + path.string() + " has schema version " +
                       std::to_string(version) +
                       " (PRAGMA user_version); headfit reads and writes COLMAP 3.6-3.8's "
                       "(up to " +
                       std::to_string(kNewestColmapSchema) +
                       "): run Debian 12's colmap 3.8, or set reconstruct.colmap to one");
    }
  }
  int UserVersion() {
    sqlite3_stmt* statement = nullptr;
    int version = 0;
    if (sqlite3_prepare_v2(db_, "PRAGMA user_version", -1, &statement, nullptr) == SQLITE_OK &&
        sqlite3_step(statement) == SQLITE_ROW) {
      version = sqlite3_column_int(statement, 0);
    }
    sqlite3_finalize(statement);
    return version;
  }
  ~Database() { sqlite3_close(db_); }
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  sqlite3_stmt* Prepare(const std::string& sql) {
    sqlite3_stmt* statement = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &statement, nullptr) != SQLITE_OK) {
      throw StageError("COLMAP database " + path_.string() + ": " + sqlite3_errmsg(db_) + " in '" +
                       sql + "'");
    }
    return statement;
  }
  std::string Error() const { return sqlite3_errmsg(db_); }
  // Runs a statement that returns no rows; StageError naming `what` otherwise.
  void StepDone(sqlite3_stmt* statement, const std::string& what) {
    if (sqlite3_step(statement) != SQLITE_DONE) {
      throw StageError("COLMAP database " + path_.string() + ": " + what + ": " + Error());
    }
  }

  std::filesystem::path path_;
  sqlite3* db_ = nullptr;
};

struct StatementDeleter {
  void operator()(sqlite3_stmt* statement) const { sqlite3_finalize(statement); }
};
using Statement = std::unique_ptr<sqlite3_stmt, StatementDeleter>;

}  // namespace

std::filesystem::path FindColmapExecutable(const std::string& name_or_path) {
  const std::string hint =
      " (install COLMAP, e.g. `apt-get install colmap`, or set reconstruct.colmap to its path)";
  if (name_or_path.find('/') != std::string::npos) {
    if (IsExecutable(name_or_path)) return name_or_path;
    throw StageError("COLMAP executable '" + name_or_path + "' not found or not executable" + hint);
  }
  const char* path_env = std::getenv("PATH");
  std::stringstream dirs(path_env ? path_env : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const auto candidate = std::filesystem::path(dir) / name_or_path;
    if (IsExecutable(candidate)) return candidate;
  }
  throw StageError("COLMAP ('" + name_or_path + "') is not on PATH" + hint);
}

void RunColmap(const std::filesystem::path& executable, const std::string& command,
               const ColmapArgs& args, const std::string& label, const std::string& progress_regex,
               int progress_total) {
  std::vector<std::string> argv_strings = {executable.string(), command};
  for (const auto& [key, value] : args) {
    argv_strings.push_back("--" + key);
    argv_strings.push_back(value);
  }
  std::string command_line;
  for (const auto& a : argv_strings) command_line += (command_line.empty() ? "" : " ") + a;
  LogVerbose("running: " + command_line);

  // argv and the environment are built before fork: between fork and exec a
  // threaded process may only make async-signal-safe calls (no setenv).
  std::vector<char*> argv;
  for (auto& a : argv_strings) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_strings = {"QT_QPA_PLATFORM=offscreen"};
  for (char** e = environ; *e; ++e) {
    if (std::string(*e).rfind("QT_QPA_PLATFORM=", 0) != 0) env_strings.emplace_back(*e);
  }
  std::vector<char*> envp;
  for (auto& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);

  int pipe_fds[2];
  if (::pipe(pipe_fds) != 0) throw StageError("pipe() failed: " + std::string(strerror(errno)));
  const pid_t parent = ::getpid();
  InterruptBlocker blocker;  // until the child is registered
  const pid_t pid = ::fork();
  if (pid < 0) throw StageError("fork() failed: " + std::string(strerror(errno)));
  if (pid == 0) {
    // Child: own process group, dies with headfit, stdout and stderr into
    // the pipe, no display needed.
    PrepareChildProcess(parent);
    ::dup2(pipe_fds[1], STDOUT_FILENO);
    ::dup2(pipe_fds[1], STDERR_FILENO);
    ::close(pipe_fds[0]);
    ::close(pipe_fds[1]);
    ::execve(argv[0], argv.data(), envp.data());
    const char message[] = "exec failed\n";
    (void)!::write(STDERR_FILENO, message, sizeof(message) - 1);
    ::_exit(127);
  }
  const ScopedChildProcessGroup child_group(pid, &blocker);
  ::close(pipe_fds[1]);

  std::optional<Progress> progress;
  std::optional<std::regex> pattern;
  if (!progress_regex.empty() && progress_total > 0) {
    progress.emplace(label, progress_total);
    pattern.emplace(progress_regex);
  }
  std::deque<std::string> tail;  // last lines, for the error message
  std::string pending;
  char buffer[4096];
  auto handle_line = [&](const std::string& line) {
    LogVerbose("[colmap " + command + "] " + line);
    tail.push_back(line);
    if (tail.size() > 12) tail.pop_front();
    if (pattern && std::regex_search(line, *pattern)) progress->Step();
  };
  while (true) {
    const ssize_t n = ::read(pipe_fds[0], buffer, sizeof(buffer));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    pending.append(buffer, n);
    size_t newline;
    while ((newline = pending.find_first_of("\r\n")) != std::string::npos) {
      const std::string line = pending.substr(0, newline);
      pending.erase(0, newline + 1);
      if (!line.empty()) handle_line(line);
    }
  }
  if (!pending.empty()) handle_line(pending);
  ::close(pipe_fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  progress.reset();
  // Stopped by Ctrl-C / SIGTERM: the interrupt handler reports and exits.
  WaitIfInterrupted();

  // One line for the console; every output line is in the stage log.
  std::string last_line = tail.empty() ? "(none)" : tail.back();
  if (last_line.size() > 200) last_line = last_line.substr(0, 200) + "...";
  if (WIFSIGNALED(status)) {
    throw StageError("COLMAP `" + command + "` crashed (signal " +
                     std::to_string(WTERMSIG(status)) + ": " + strsignal(WTERMSIG(status)) +
                     "); last output: " + last_line +
                     "; full output in the stage's log.txt (rerun to retry)");
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw StageError("COLMAP `" + command + "` failed (exit status " +
                     std::to_string(WEXITSTATUS(status)) + "); last output: " + last_line +
                     "; full output in the stage's log.txt");
  }
}

std::vector<ColmapDatabaseImage> ReadColmapDatabaseImages(const std::filesystem::path& database) {
  Database db(database, false);
  Statement statement(db.Prepare("SELECT image_id, camera_id, name FROM images"));
  std::vector<ColmapDatabaseImage> images;
  int rc;
  while ((rc = sqlite3_step(statement.get())) == SQLITE_ROW) {
    ColmapDatabaseImage image;
    image.image_id = sqlite3_column_int(statement.get(), 0);
    image.camera_id = sqlite3_column_int(statement.get(), 1);
    image.name = reinterpret_cast<const char*>(sqlite3_column_text(statement.get(), 2));
    images.push_back(image);
  }
  if (rc != SQLITE_DONE)
    throw StageError("COLMAP database " + database.string() + ": " + db.Error());
  return images;
}

void WriteColmapDatabaseCamera(const std::filesystem::path& database, const ColmapCamera& camera) {
  Database db(database, true);
  Statement statement(db.Prepare(
      "UPDATE cameras SET model = ?, width = ?, height = ?, params = ?, prior_focal_length = 1 "
      "WHERE camera_id = ?"));
  sqlite3_bind_int(statement.get(), 1, ColmapModelId(camera.model));
  sqlite3_bind_int(statement.get(), 2, camera.width);
  sqlite3_bind_int(statement.get(), 3, camera.height);
  sqlite3_bind_blob(statement.get(), 4, camera.params.data(),
                    static_cast<int>(camera.params.size() * sizeof(double)), SQLITE_TRANSIENT);
  sqlite3_bind_int(statement.get(), 5, camera.camera_id);
  if (sqlite3_step(statement.get()) != SQLITE_DONE) {
    throw StageError("COLMAP database " + database.string() + ": " + db.Error());
  }
  if (sqlite3_changes(db.db_) != 1) {
    throw StageError("COLMAP database " + database.string() + ": no camera " +
                     std::to_string(camera.camera_id));
  }
}

bool SetColmapCameraSharing(const std::filesystem::path& database, bool shared) {
  Database db(database, true);
  const auto step_done = [&](sqlite3_stmt* statement, const std::string& what) {
    db.StepDone(statement, what);
  };
  Statement begin(db.Prepare("BEGIN"));
  step_done(begin.get(), "begin");
  struct Row {
    int image_id, camera_id, width, height;
  };
  std::vector<Row> rows;
  {
    Statement read(db.Prepare(
        "SELECT images.image_id, images.camera_id, cameras.width, cameras.height FROM images "
        "JOIN cameras ON images.camera_id = cameras.camera_id ORDER BY images.image_id"));
    while (sqlite3_step(read.get()) == SQLITE_ROW) {
      rows.push_back({sqlite3_column_int(read.get(), 0), sqlite3_column_int(read.get(), 1),
                      sqlite3_column_int(read.get(), 2), sqlite3_column_int(read.get(), 3)});
    }
  }
  if (rows.empty()) return true;
  Statement assign(db.Prepare("UPDATE images SET camera_id = ? WHERE image_id = ?"));
  const auto assign_camera = [&](int image_id, int camera_id) {
    sqlite3_reset(assign.get());
    sqlite3_bind_int(assign.get(), 1, camera_id);
    sqlite3_bind_int(assign.get(), 2, image_id);
    step_done(assign.get(), "camera of image " + std::to_string(image_id));
  };
  if (shared) {
    for (const Row& row : rows) {
      if (row.width != rows[0].width || row.height != rows[0].height) return false;  // rolled back
    }
    for (const Row& row : rows) assign_camera(row.image_id, rows[0].camera_id);
  } else {
    Statement copy(db.Prepare(
        "INSERT INTO cameras (model, width, height, params, prior_focal_length) SELECT model, "
        "width, height, params, prior_focal_length FROM cameras WHERE camera_id = ?"));
    std::vector<int> used;
    for (const Row& row : rows) {
      if (std::find(used.begin(), used.end(), row.camera_id) == used.end()) {
        used.push_back(row.camera_id);
        continue;
      }
      sqlite3_reset(copy.get());
      sqlite3_bind_int(copy.get(), 1, row.camera_id);
      step_done(copy.get(), "copy of camera " + std::to_string(row.camera_id));
      assign_camera(row.image_id, static_cast<int>(sqlite3_last_insert_rowid(db.db_)));
    }
  }
  Statement unused(
      db.Prepare("DELETE FROM cameras WHERE camera_id NOT IN (SELECT camera_id FROM images)"));
  step_done(unused.get(), "unused cameras");
  Statement commit(db.Prepare("COMMIT"));
  step_done(commit.get(), "commit");
  return true;
}

std::vector<ColmapFeatures> ReadColmapFeatures(const std::filesystem::path& database) {
  Database db(database, false);
  Statement statement(db.Prepare(
      "SELECT images.image_id, keypoints.rows, keypoints.cols, keypoints.data, descriptors.rows, "
      "descriptors.cols, descriptors.data FROM images JOIN keypoints ON images.image_id = "
      "keypoints.image_id JOIN descriptors ON images.image_id = descriptors.image_id ORDER BY "
      "images.image_id"));
  std::vector<ColmapFeatures> features;
  int rc = 0;
  while ((rc = sqlite3_step(statement.get())) == SQLITE_ROW) {
    ColmapFeatures f;
    f.image_id = sqlite3_column_int(statement.get(), 0);
    const int rows = sqlite3_column_int(statement.get(), 1);
    const int cols = sqlite3_column_int(statement.get(), 2);
    const int descriptor_rows = sqlite3_column_int(statement.get(), 4);
    const int descriptor_cols = sqlite3_column_int(statement.get(), 5);
    const auto* keypoints = static_cast<const float*>(sqlite3_column_blob(statement.get(), 3));
    const auto* descriptors =
        static_cast<const uint8_t*>(sqlite3_column_blob(statement.get(), 6));
    if (rows != descriptor_rows || descriptor_cols != 128 || cols < 2 ||
        (rows > 0 && (keypoints == nullptr || descriptors == nullptr)) ||
        sqlite3_column_bytes(statement.get(), 3) != static_cast<int>(rows * cols * sizeof(float)) ||
        sqlite3_column_bytes(statement.get(), 6) != rows * 128) {
      throw StageError("COLMAP database " + database.string() + ": image " +
                       std::to_string(f.image_id) + " has " + std::to_string(rows) +
                       " keypoints but " + std::to_string(descriptor_rows) + " descriptors");
    }
    f.keypoints.resize(rows);
    for (int r = 0; r < rows; ++r) f.keypoints[r] = {keypoints[r * cols], keypoints[r * cols + 1]};
    f.descriptors.assign(descriptors, descriptors + static_cast<size_t>(rows) * 128);
    features.push_back(std::move(f));
  }
  if (rc != SQLITE_DONE) {
    throw StageError("COLMAP database " + database.string() + ": " + db.Error());
  }
  return features;
}

void WriteColmapMatches(const std::filesystem::path& database,
                        const std::vector<ColmapPairMatches>& pairs) {
  Database db(database, true);
  Statement begin(db.Prepare("BEGIN"));
  db.StepDone(begin.get(), "begin");
  Statement clear_matches(db.Prepare("DELETE FROM matches"));
  db.StepDone(clear_matches.get(), "matches");
  Statement clear_geometries(db.Prepare("DELETE FROM two_view_geometries"));
  db.StepDone(clear_geometries.get(), "two_view_geometries");
  Statement write_matches(
      db.Prepare("INSERT INTO matches (pair_id, rows, cols, data) VALUES (?, ?, 2, ?)"));
  // config 3: UNCALIBRATED (src/estimators/two_view_geometry.h), F in column 5.
  Statement write_geometry(db.Prepare(
      "INSERT INTO two_view_geometries (pair_id, rows, cols, data, config, F, E, H, qvec, tvec) "
      "VALUES (?, ?, 2, ?, ?, ?, ?, ?, ?, ?)"));
  const auto flatten = [](const std::vector<std::pair<uint32_t, uint32_t>>& matches) {
    std::vector<uint32_t> flat;
    flat.reserve(2 * matches.size());
    for (const auto& [a, b] : matches) {
      flat.push_back(a);
      flat.push_back(b);
    }
    return flat;
  };
  for (const ColmapPairMatches& pair : pairs) {
    const int64_t pair_id = ColmapPairId(pair.image_id1, pair.image_id2);
    const std::vector<uint32_t> raw = flatten(pair.matches);
    sqlite3_reset(write_matches.get());
    sqlite3_bind_int64(write_matches.get(), 1, pair_id);
    sqlite3_bind_int(write_matches.get(), 2, static_cast<int>(pair.matches.size()));
    sqlite3_bind_blob(write_matches.get(), 3, raw.data(),
                      static_cast<int>(raw.size() * sizeof(uint32_t)), SQLITE_TRANSIENT);
    db.StepDone(write_matches.get(), "matches of pair " + std::to_string(pair_id));
    if (pair.verified.empty()) continue;  // the mapper reads verified pairs only

    const std::vector<uint32_t> inliers = flatten(pair.verified);
    // Row-major 3x3 as COLMAP stores its Eigen matrices; zero E and H, the
    // identity rotation and zero translation of an uncalibrated pair.
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> f = pair.fundamental;
    const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> zero =
        Eigen::Matrix<double, 3, 3, Eigen::RowMajor>::Zero();
    const double qvec[4] = {1, 0, 0, 0};
    const double tvec[3] = {0, 0, 0};
    sqlite3_reset(write_geometry.get());
    sqlite3_bind_int64(write_geometry.get(), 1, pair_id);
    sqlite3_bind_int(write_geometry.get(), 2, static_cast<int>(pair.verified.size()));
    sqlite3_bind_blob(write_geometry.get(), 3, inliers.data(),
                      static_cast<int>(inliers.size() * sizeof(uint32_t)), SQLITE_TRANSIENT);
    sqlite3_bind_int(write_geometry.get(), 4, 3);
    sqlite3_bind_blob(write_geometry.get(), 5, f.data(), 9 * sizeof(double), SQLITE_TRANSIENT);
    sqlite3_bind_blob(write_geometry.get(), 6, zero.data(), 9 * sizeof(double), SQLITE_TRANSIENT);
    sqlite3_bind_blob(write_geometry.get(), 7, zero.data(), 9 * sizeof(double), SQLITE_TRANSIENT);
    sqlite3_bind_blob(write_geometry.get(), 8, qvec, sizeof(qvec), SQLITE_TRANSIENT);
    sqlite3_bind_blob(write_geometry.get(), 9, tvec, sizeof(tvec), SQLITE_TRANSIENT);
    db.StepDone(write_geometry.get(), "two-view geometry of pair " + std::to_string(pair_id));
  }
  Statement commit(db.Prepare("COMMIT"));
  db.StepDone(commit.get(), "commit");
}

void MergeColmapDatabases(const std::filesystem::path& target,
                          const std::vector<std::filesystem::path>& sources) {
  Database db(target, true);
  const auto run = [&](const std::string& sql, const std::string& what) {
    Statement statement(db.Prepare(sql));
    db.StepDone(statement.get(), what);
  };
  for (const std::filesystem::path& source : sources) {
    {
      Statement attach(db.Prepare("ATTACH DATABASE ? AS source"));
      sqlite3_bind_text(attach.get(), 1, source.c_str(), -1, SQLITE_TRANSIENT);
      db.StepDone(attach.get(), "attach " + source.string());
    }
    run("BEGIN", "begin");
    std::map<int, int> camera_of;
    {
      Statement cameras(db.Prepare("SELECT camera_id FROM source.cameras ORDER BY camera_id"));
      Statement copy(db.Prepare(
          "INSERT INTO main.cameras (model, width, height, params, prior_focal_length) SELECT "
          "model, width, height, params, prior_focal_length FROM source.cameras WHERE "
          "camera_id = ?"));
      while (sqlite3_step(cameras.get()) == SQLITE_ROW) {
        const int id = sqlite3_column_int(cameras.get(), 0);
        sqlite3_reset(copy.get());
        sqlite3_bind_int(copy.get(), 1, id);
        db.StepDone(copy.get(), "camera " + std::to_string(id) + " of " + source.string());
        camera_of[id] = static_cast<int>(sqlite3_last_insert_rowid(db.db_));
      }
    }
    {
      Statement images(
          db.Prepare("SELECT image_id, camera_id FROM source.images ORDER BY image_id"));
      Statement copy_image(db.Prepare(
          "INSERT INTO main.images (name, camera_id, prior_qw, prior_qx, prior_qy, prior_qz, "
          "prior_tx, prior_ty, prior_tz) SELECT name, ?, prior_qw, prior_qx, prior_qy, prior_qz, "
          "prior_tx, prior_ty, prior_tz FROM source.images WHERE image_id = ?"));
      Statement copy_keypoints(db.Prepare(
          "INSERT INTO main.keypoints (image_id, rows, cols, data) SELECT ?, rows, cols, data "
          "FROM source.keypoints WHERE image_id = ?"));
      Statement copy_descriptors(db.Prepare(
          "INSERT INTO main.descriptors (image_id, rows, cols, data) SELECT ?, rows, cols, data "
          "FROM source.descriptors WHERE image_id = ?"));
      while (sqlite3_step(images.get()) == SQLITE_ROW) {
        const int id = sqlite3_column_int(images.get(), 0);
        const int camera = sqlite3_column_int(images.get(), 1);
        const std::string what = "image " + std::to_string(id) + " of " + source.string();
        if (!camera_of.count(camera)) throw StageError(what + ": no camera " + std::to_string(camera));
        sqlite3_reset(copy_image.get());
        sqlite3_bind_int(copy_image.get(), 1, camera_of[camera]);
        sqlite3_bind_int(copy_image.get(), 2, id);
        db.StepDone(copy_image.get(), what);
        const int new_id = static_cast<int>(sqlite3_last_insert_rowid(db.db_));
        for (sqlite3_stmt* copy : {copy_keypoints.get(), copy_descriptors.get()}) {
          sqlite3_reset(copy);
          sqlite3_bind_int(copy, 1, new_id);
          sqlite3_bind_int(copy, 2, id);
          db.StepDone(copy, what + ": features");
        }
      }
    }
    run("COMMIT", "commit");
    run("DETACH DATABASE source", "detach " + source.string());
  }
}

std::vector<std::pair<std::string, int>> ReadColmapKeypointCounts(
    const std::filesystem::path& database) {
  Database db(database, false);
  Statement statement(db.Prepare(
      "SELECT images.name, COALESCE(keypoints.rows, 0) FROM images LEFT JOIN keypoints ON "
      "images.image_id = keypoints.image_id"));
  std::vector<std::pair<std::string, int>> counts;
  while (sqlite3_step(statement.get()) == SQLITE_ROW) {
    counts.emplace_back(reinterpret_cast<const char*>(sqlite3_column_text(statement.get(), 0)),
                        sqlite3_column_int(statement.get(), 1));
  }
  return counts;
}

std::map<int, int> AppendColmapTracks(
    const std::filesystem::path& database,
    const std::map<int, std::vector<std::optional<Eigen::Vector2d>>>& points_by_image) {
  Database db(database, true);
  const std::string where = "COLMAP database " + database.string() + ": ";
  const auto step_done = [&](sqlite3_stmt* statement, const std::string& what) {
    db.StepDone(statement, what);
  };
  Statement begin(db.Prepare("BEGIN"));
  step_done(begin.get(), "begin");
  std::map<int, int> first_added;
  {
    Statement read(db.Prepare("SELECT rows, cols, data FROM keypoints WHERE image_id = ?"));
    Statement write(db.Prepare("UPDATE keypoints SET rows = ?, data = ? WHERE image_id = ?"));
    for (const auto& [image_id, points] : points_by_image) {
      sqlite3_reset(read.get());
      sqlite3_bind_int(read.get(), 1, image_id);
      if (sqlite3_step(read.get()) != SQLITE_ROW) {
        throw StageError(where + "no keypoints for image " + std::to_string(image_id));
      }
      const int rows = sqlite3_column_int(read.get(), 0);
      const int cols = sqlite3_column_int(read.get(), 1);
      if (cols != 2 && cols != 4 && cols != 6) {
        throw StageError(where + "keypoints with " + std::to_string(cols) + " columns");
      }
      const auto* data = static_cast<const float*>(sqlite3_column_blob(read.get(), 2));
      std::vector<float> keypoints(data, data + static_cast<size_t>(rows) * cols);
      for (const auto& point : points) {
        // Unseen points still take a row, so that index t is entry t everywhere.
        const Eigen::Vector2d xy = point.value_or(Eigen::Vector2d(-1.0, -1.0));
        std::vector<float> row(cols, 0.0f);
        row[0] = static_cast<float>(xy.x());
        row[1] = static_cast<float>(xy.y());
        // Unit scale: (scale, orientation) or the affine shape's identity.
        if (cols >= 4) row[2] = 1.0f;
        if (cols == 6) row[5] = 1.0f;
        keypoints.insert(keypoints.end(), row.begin(), row.end());
      }
      first_added[image_id] = rows;
      sqlite3_reset(write.get());
      sqlite3_bind_int(write.get(), 1, rows + static_cast<int>(points.size()));
      sqlite3_bind_blob(write.get(), 2, keypoints.data(),
                        static_cast<int>(keypoints.size() * sizeof(float)), SQLITE_TRANSIENT);
      sqlite3_bind_int(write.get(), 3, image_id);
      step_done(write.get(), "keypoints of image " + std::to_string(image_id));
    }
  }
  Statement read(db.Prepare("SELECT rows, data FROM two_view_geometries WHERE pair_id = ?"));
  // A pair's existing row keeps its geometry (F, E, H) and becomes at least
  // calibrated; a pair without one gets a calibrated row.
  Statement write(db.Prepare(
      "INSERT INTO two_view_geometries (pair_id, rows, cols, data, config) VALUES (?, ?, 2, ?, 2) "
      "ON CONFLICT(pair_id) DO UPDATE SET rows = excluded.rows, data = excluded.data, "
      "config = MAX(config, 2)"));
  for (auto a = points_by_image.begin(); a != points_by_image.end(); ++a) {
    for (auto b = std::next(a); b != points_by_image.end(); ++b) {
      // Ascending image ids: a's index first, as COLMAP stores the pair.
      std::vector<uint32_t> added;
      const size_t count = std::min(a->second.size(), b->second.size());
      for (size_t t = 0; t < count; ++t) {
        if (!a->second[t] || !b->second[t]) continue;
        added.push_back(static_cast<uint32_t>(first_added[a->first] + t));
        added.push_back(static_cast<uint32_t>(first_added[b->first] + t));
      }
      if (added.empty()) continue;
      const int64_t pair_id = ColmapPairId(a->first, b->first);
      std::vector<uint32_t> matches;  // the verified ones first
      sqlite3_reset(read.get());
      sqlite3_bind_int64(read.get(), 1, pair_id);
      if (sqlite3_step(read.get()) == SQLITE_ROW) {
        const int rows = sqlite3_column_int(read.get(), 0);
        const auto* data = static_cast<const uint32_t*>(sqlite3_column_blob(read.get(), 1));
        if (data) matches.assign(data, data + 2 * static_cast<size_t>(rows));
      }
      matches.insert(matches.end(), added.begin(), added.end());
      sqlite3_reset(write.get());
      sqlite3_bind_int64(write.get(), 1, pair_id);
      sqlite3_bind_int(write.get(), 2, static_cast<int>(matches.size() / 2));
      sqlite3_bind_blob(write.get(), 3, matches.data(),
                        static_cast<int>(matches.size() * sizeof(uint32_t)), SQLITE_TRANSIENT);
      step_done(write.get(), "two-view geometry " + std::to_string(pair_id));
    }
  }
  Statement commit(db.Prepare("COMMIT"));
  step_done(commit.get(), "commit");
  return first_added;
}

}  // namespace headfit
