#include "core/data_dir.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <optional>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

namespace fs = std::filesystem;
using internal::FindDataFileIn;

const fs::path kFile = "configs/default.yaml";

// Three data folders, each with or without the file.
class DataDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = testing::MakeTempDir("data-dir");
    for (const char* name : {"env", "installed", "source"}) fs::create_directories(root_ / name);
  }
  void Put(const char* dir) { WriteFileAtomic(root_ / dir / kFile, dir); }
  fs::path Dir(const char* dir) const { return root_ / dir; }
  // The message of the InputError FindDataFileIn throws ("" if none).
  std::string ErrorOf(const char* env) const {
    try {
      FindDataFileIn(kFile, env, Dir("installed"), Dir("source"));
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }

  fs::path root_;
};

TEST_F(DataDirTest, EnvironmentOverrideComesFirst) {
  Put("env");
  Put("installed");
  Put("source");
  EXPECT_EQ(FindDataFileIn(kFile, Dir("env").c_str(), Dir("installed"), Dir("source")),
            Dir("env") / kFile);
}

TEST_F(DataDirTest, EnvironmentOverrideWithoutTheFileIsAnErrorNotAFallThrough) {
  Put("installed");
  Put("source");
  const std::string message = ErrorOf(Dir("env").c_str());
  EXPECT_NE(message.find("HEADFIT_DATA_DIR=" + Dir("env").string()), std::string::npos) << message;
  EXPECT_NE(message.find((Dir("env") / kFile).string()), std::string::npos) << message;
}

TEST_F(DataDirTest, InstalledDataBeforeTheSourceTree) {
  Put("installed");
  Put("source");
  EXPECT_EQ(FindDataFileIn(kFile, nullptr, Dir("installed"), Dir("source")),
            Dir("installed") / kFile);
  // An empty variable counts as unset.
  EXPECT_EQ(FindDataFileIn(kFile, "", Dir("installed"), Dir("source")), Dir("installed") / kFile);
  fs::remove(Dir("installed") / kFile);
  EXPECT_EQ(FindDataFileIn(kFile, nullptr, Dir("installed"), Dir("source")), Dir("source") / kFile);
  // The relative path from bin/ (with its "..") is normalised in the answer.
  EXPECT_EQ(FindDataFileIn(kFile, nullptr, Dir("env") / ".." / "source", Dir("installed")),
            Dir("source") / kFile);
}

TEST_F(DataDirTest, MissingEverywhereNamesTheFileAndEveryPlaceTried) {
  const std::string message = ErrorOf(nullptr);
  EXPECT_NE(message.find("configs/default.yaml was not found"), std::string::npos) << message;
  EXPECT_NE(message.find((Dir("installed") / kFile).string()), std::string::npos) << message;
  EXPECT_NE(message.find((Dir("source") / kFile).string()), std::string::npos) << message;
  EXPECT_NE(message.find("HEADFIT_DATA_DIR"), std::string::npos) << message;
}

// The real lookup from a test binary in the build folder (no share/headfit
// beside it): the source tree, unless the variable says otherwise.
TEST(FindDataFileTest, BuildFolderFindsTheSourceTreeAndHonoursTheVariable) {
  const char* old = std::getenv("HEADFIT_DATA_DIR");
  const std::optional<std::string> saved = old ? std::optional<std::string>(old) : std::nullopt;
  ::unsetenv("HEADFIT_DATA_DIR");
  EXPECT_EQ(FindDataFile(kFile), testing::SourceDir() / kFile);
  EXPECT_FALSE(ExecutableDir().empty());

  const fs::path dir = testing::MakeTempDir("data-dir-env");
  WriteFileAtomic(dir / kFile, "fit: {}\n");
  ::setenv("HEADFIT_DATA_DIR", dir.c_str(), 1);
  EXPECT_EQ(FindDataFile(kFile), dir / kFile);
  EXPECT_THROW(FindDataFile("configs/lad_landmarks.json"), InputError);
  if (saved) {
    ::setenv("HEADFIT_DATA_DIR", saved->c_str(), 1);
  } else {
    ::unsetenv("HEADFIT_DATA_DIR");
  }
}

}  // namespace
}  // namespace headfit
