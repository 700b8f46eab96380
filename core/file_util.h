// File helpers: whole-file reads, atomic writes and content hashes.
#ifndef HEADFIT_CORE_FILE_UTIL_H_
#define HEADFIT_CORE_FILE_UTIL_H_

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace headfit {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// Reads a whole file; throws InputError naming the file if it cannot.
std::string ReadFileToString(const fs::path& path);

// Writes `content` to `path` through a temporary file in the same folder
// followed by a rename, so readers never see a half-written file.
void WriteFileAtomic(const fs::path& path, std::string_view content);

// For writers that need a path (OpenMesh, external tools): write to
// temp_path(), then Commit() renames it onto the final path. A destroyed,
// uncommitted AtomicFile removes its temporary file.
class AtomicFile {
 public:
  explicit AtomicFile(fs::path final_path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const fs::path& temp_path() const { return temp_path_; }
  const fs::path& final_path() const { return final_path_; }
  // Throws StageError if the temporary file is missing or the rename fails.
  void Commit();

 private:
  fs::path final_path_;
  fs::path temp_path_;
  bool committed_ = false;
};

// A temporary file name beside `path` that keeps its extension (writers such
// as OpenMesh pick the format from it): "a.obj" -> "a.tmp-<pid>-<n>.obj".
fs::path TemporaryPathFor(const fs::path& path);

// True for names made by TemporaryPathFor (left over by a killed process).
bool IsTemporaryPath(const fs::path& path);

// Lower-case hex SHA-256 of bytes / of a file's content.
std::string Sha256Hex(std::string_view data);
std::string Sha256OfFile(const fs::path& path);

// JSON files. Reading throws InputError with the file name and parse error.
Json ReadJsonFile(const fs::path& path);
void WriteJsonFile(const fs::path& path, const Json& json);

}  // namespace headfit

#endif  // HEADFIT_CORE_FILE_UTIL_H_
