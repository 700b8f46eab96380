// `cmake --install` as a user runs it: the installed headfit, started from
// another folder after its prefix was moved, finds the default configuration,
// the sample model, the black-box example and the LAD landmark map under its
// own share/headfit. Each installed data file is changed after the install,
// so that reading the source tree's copy instead would show.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <string>
#include <vector>

#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

struct Result {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

// Runs `command` with the shell in `dir`, without the variables that would
// point headfit at other data or programs.
Result RunIn(const fs::path& dir, const std::string& command) {
  const std::string line = "cd '" + dir.string() +
                           "' && env -u HEADFIT_DATA_DIR -u HEADFIT_DEFAULT_CONFIG "
                           "-u HEADFIT_COMMAND_PATH " +
                           command + " 2>&1";
  Result result;
  FILE* pipe = ::popen(line.c_str(), "r");
  if (pipe == nullptr) return result;
  std::array<char, 4096> buffer;
  size_t n = 0;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) {
    result.output.append(buffer.data(), n);
  }
  const int status = ::pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

class InstallTest : public ::testing::Test {
 protected:
  // One install per test process (ctest runs each case in its own).
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::MakeTempDir("install"));
    const fs::path prefix = *root_ / "prefix";
    const Result install =
        RunIn(*root_, std::string("'") + HEADFIT_CMAKE_COMMAND + "' --install '" +
                          HEADFIT_BINARY_DIR + "' --prefix '" + prefix.string() + "'");
    install_output_ = new std::string(install.output);
    if (install.exit_code != 0) return;
    // A relocated prefix: nothing may point at where it was installed.
    fs::rename(prefix, Moved());
    fs::create_directories(Elsewhere());
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
    delete install_output_;
  }
  void SetUp() override {
    ASSERT_TRUE(fs::exists(Moved() / "bin" / "headfit")) << *install_output_;
  }

  static fs::path Moved() { return *root_ / "moved prefix"; }  // a space on purpose
  static fs::path Share() { return Moved() / "share" / "headfit"; }
  static fs::path Elsewhere() { return *root_ / "elsewhere"; }
  static Result Headfit(const std::string& arguments) {
    return RunIn(Elsewhere(), "'" + (Moved() / "bin" / "headfit").string() + "' " + arguments);
  }

  static fs::path* root_;
  static std::string* install_output_;
};

fs::path* InstallTest::root_ = nullptr;
std::string* InstallTest::install_output_ = nullptr;

TEST_F(InstallTest, InstallsTheProgramsAndTheirDataOnly) {
  std::vector<std::string> programs;
  for (const auto& entry : fs::directory_iterator(Moved() / "bin")) {
    programs.push_back(entry.path().filename().string());
  }
  std::sort(programs.begin(), programs.end());
  EXPECT_EQ(programs, (std::vector<std::string>{"headfit", "headfit_blackbox_example"}));
  for (const char* file : {"configs/default.yaml", "configs/lad_landmarks.json",
                           "sample_data/model/model.json", "sample_data/model/base.obj",
                           "sample_data/model/landmarks.json", "sample_data/blackbox/model.json"}) {
    EXPECT_TRUE(fs::exists(Share() / file)) << file;
  }
  EXPECT_FALSE(fs::exists(Share() / "sample_data" / "photos"));
}

TEST_F(InstallTest, MovedInstallRunsFromAnyFolderOnItsOwnDefaultConfigAndModel) {
  // The sample model, with the default configuration loaded first.
  const Result info = Headfit("model info '" + (Share() / "sample_data" / "model").string() + "'");
  ASSERT_EQ(info.exit_code, 0) << info.output;
  EXPECT_NE(info.output.find("params     34"), std::string::npos) << info.output;
  EXPECT_NE(info.output.find("landmarks  68"), std::string::npos) << info.output;

  // `run` without --model takes the installed sample model and the installed
  // default.yaml, marked with a value the source tree's copy does not have.
  const fs::path config = Share() / "configs" / "default.yaml";
  std::string yaml = ReadFileToString(config);
  const std::string from = "  min_images: 2\n";
  ASSERT_NE(yaml.find(from), std::string::npos);
  yaml.replace(yaml.find(from), from.size(), "  min_images: 3\n");
  WriteFileAtomic(config, yaml);
  const fs::path photos = testing::SourceDir() / "sample_data" / "photos";
  const Result run = Headfit("run '" + photos.string() + "' -o work --to ingest");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const Json workspace = ReadJsonFile(Elsewhere() / "work" / "workspace.json");
  EXPECT_EQ(fs::path(workspace.value("model", "")).lexically_normal(),
            Share() / "sample_data" / "model")
      << workspace.dump();
  const std::string effective = ReadFileToString(Elsewhere() / "work" / "config.yaml");
  EXPECT_NE(effective.find("min_images: 3"), std::string::npos) << effective;

  // The black-box example model runs the program installed beside headfit.
  const Result blackbox =
      Headfit("model info '" + (Share() / "sample_data" / "blackbox").string() + "'");
  ASSERT_EQ(blackbox.exit_code, 0) << blackbox.output;
  EXPECT_NE(blackbox.output.find("params     5"), std::string::npos) << blackbox.output;
  EXPECT_NE(blackbox.output.find("none (black box)"), std::string::npos) << blackbox.output;
}

TEST_F(InstallTest, MovedInstallReadsItsOwnLadLandmarkMap) {
  HEADFIT_REQUIRE_SHARED("lad/avatar_lad.xml");
  // Keep 10 of the installed map's landmarks: the source tree's map has 68.
  const fs::path map = Share() / "configs" / "lad_landmarks.json";
  Json json = ReadJsonFile(map);
  ASSERT_GT(json["landmarks"].size(), 10u);
  json["landmarks"].erase(json["landmarks"].begin() + 10, json["landmarks"].end());
  WriteFileAtomic(map, json.dump(2));
  const fs::path lad = testing::SharedDataDir() / "lad" / "avatar_lad.xml";
  const Result info = Headfit("model info '" + lad.string() + "'");
  ASSERT_EQ(info.exit_code, 0) << info.output;
  EXPECT_NE(info.output.find("landmarks  10\n"), std::string::npos) << info.output;
}

TEST_F(InstallTest, DataDirVariableOverridesAndAMissingFileIsOneLine) {
  const fs::path empty = *root_ / "empty data";
  fs::create_directories(empty);
  const Result wrong =
      RunIn(Elsewhere(), "HEADFIT_DATA_DIR='" + empty.string() + "' '" +
                             (Moved() / "bin" / "headfit").string() + "' model info '" +
                             (Share() / "sample_data" / "model").string() + "'");
  EXPECT_EQ(wrong.exit_code, 1) << wrong.output;
  EXPECT_NE(wrong.output.find("HEADFIT_DATA_DIR=" + empty.string()), std::string::npos)
      << wrong.output;
  EXPECT_NE(wrong.output.find("configs/default.yaml"), std::string::npos) << wrong.output;
  EXPECT_EQ(std::count(wrong.output.begin(), wrong.output.end(), '\n'), 1) << wrong.output;
}

}  // namespace
}  // namespace headfit
