#include "core/testing.h"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>

#include "core/error.h"

namespace headfit::testing {

std::filesystem::path SourceDir() { return HEADFIT_SOURCE_DIR; }

std::filesystem::path SharedDataDir() {
  if (const char* env = std::getenv("HEADFIT_SHARED_DIR")) {
    return std::filesystem::path(env) / "data";
  }
  return (SourceDir() / ".." / "shared" / "data").lexically_normal();
}

std::filesystem::path MakeTempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("headfit-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

bool RunningUnderCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

bool ProcessAlive(pid_t pid) {
  if (::kill(pid, 0) != 0) return false;
  // The state is the first field after the command name, which is in
  // parentheses and may itself contain ") ".
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  std::getline(stat, line);
  const size_t paren = line.rfind(')');
  return paren == std::string::npos || line.size() < paren + 3 || line[paren + 2] != 'Z';
}

std::string WithExifOrientation(const std::string& jpeg, int orientation) {
  // Big-endian TIFF header, IFD0 at offset 8 with one SHORT entry (0x0112),
  // no next IFD.
  std::string tiff("MM\0*\0\0\0\x08\0\x01\x01\x12\0\x03\0\0\0\x01", 18);
  tiff += static_cast<char>(0);
  tiff += static_cast<char>(orientation);
  tiff += std::string(6, '\0');
  const std::string payload = std::string("Exif\0\0", 6) + tiff;
  std::string app1("\xff\xe1", 2);
  app1 += static_cast<char>((payload.size() + 2) >> 8);
  app1 += static_cast<char>((payload.size() + 2) & 255);
  return jpeg.substr(0, 2) + app1 + payload + jpeg.substr(2);
}

::testing::AssertionResult HasAll(const std::string& text,
                                  std::initializer_list<const char*> parts) {
  for (const char* part : parts) {
    if (text.find(part) == std::string::npos) {
      return ::testing::AssertionFailure() << "\"" << text << "\" lacks \"" << part << "\"";
    }
  }
  return ::testing::AssertionSuccess();
}

std::string InputErrorOf(const std::function<void()>& action) {
  try {
    action();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError thrown";
  return "";
}

}  // namespace headfit::testing
