#include "core/testing.h"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <iostream>
#include <mutex>
#include <vector>

#include "core/error.h"

namespace headfit::testing {

std::filesystem::path SourceDir() { return HEADFIT_SOURCE_DIR; }

std::filesystem::path SharedDataDir() {
  if (const char* env = std::getenv("HEADFIT_SHARED_DIR")) {
    return std::filesystem::path(env) / "data";
  }
  return (SourceDir() / ".." / "shared" / "data").lexically_normal();
}

namespace {

// Whose end decides a temporary folder's fate.
enum class TempDirOwner { kTest, kSuite, kProgram };

// Removes the folders MakeTempDir made once their owner ends without a
// failure: without it every run leaves its folders in /tmp, and repeated test
// runs fill the disk. A failure keeps them, since they are its evidence.
class TempDirJanitor : public ::testing::EmptyTestEventListener {
 public:
  // The one janitor, appended to gtest's listeners on first use (gtest owns it).
  static TempDirJanitor& Get() {
    static TempDirJanitor* const janitor = [] {
      auto* created = new TempDirJanitor;
      ::testing::UnitTest::GetInstance()->listeners().Append(created);
      return created;
    }();
    return *janitor;
  }

  void Register(const std::filesystem::path& dir, TempDirOwner owner) {
    std::lock_guard<std::mutex> lock(mutex_);
    dirs_.push_back({dir, owner});
  }

  void OnTestEnd(const ::testing::TestInfo& test) override {
    Settle(TempDirOwner::kTest, !test.result()->Failed(),
           test.test_suite_name() + std::string(".") + test.name());
  }
  void OnTestSuiteEnd(const ::testing::TestSuite& suite) override {
    Settle(TempDirOwner::kSuite, !suite.Failed(), suite.name());
  }
  void OnTestProgramEnd(const ::testing::UnitTest& unit_test) override {
    Settle(TempDirOwner::kProgram, !unit_test.Failed(), "the test program");
  }

 private:
  struct OwnedDir {
    std::filesystem::path dir;
    TempDirOwner owner;
  };

  void Settle(TempDirOwner ending, bool passed, const std::string& who) {
    std::vector<std::filesystem::path> ended;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (auto it = dirs_.begin(); it != dirs_.end();) {
        if (it->owner == ending) {
          ended.push_back(it->dir);
          it = dirs_.erase(it);
        } else {
          ++it;
        }
      }
    }
    const char* keep = std::getenv("HEADFIT_KEEP_TEST_DIRS");
    const bool keep_all = keep != nullptr && std::string(keep) == "1";
    for (const auto& dir : ended) {
      std::error_code ec;
      if (!std::filesystem::exists(dir, ec)) continue;
      if (passed && !keep_all) {
        std::filesystem::remove_all(dir, ec);
      } else if (!passed) {
        std::cerr << "kept the temporary folder of failed " << who << ": " << dir.string() << "\n";
      }
    }
  }

  std::mutex mutex_;
  std::vector<OwnedDir> dirs_;
};

std::filesystem::path MakeFreshTempDir(const std::string& name, TempDirOwner owner) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("headfit-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  TempDirJanitor::Get().Register(dir, owner);
  return dir;
}

}  // namespace

std::filesystem::path MakeTempDir(const std::string& name) {
  const ::testing::UnitTest& unit_test = *::testing::UnitTest::GetInstance();
  TempDirOwner owner = TempDirOwner::kProgram;
  if (unit_test.current_test_info() != nullptr) {
    owner = TempDirOwner::kTest;
  } else if (unit_test.current_test_suite() != nullptr) {
    owner = TempDirOwner::kSuite;
  }
  return MakeFreshTempDir(name, owner);
}

std::filesystem::path MakeProgramTempDir(const std::string& name) {
  return MakeFreshTempDir(name, TempDirOwner::kProgram);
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
