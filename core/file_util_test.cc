#include "core/file_util.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/testing.h"

namespace headfit {
namespace {

TEST(FileUtilTest, AtomicWriteReplacesContentAndLeavesNoTemporary) {
  const auto dir = testing::MakeTempDir("atomic");
  const auto path = dir / "out.txt";
  WriteFileAtomic(path, "first");
  WriteFileAtomic(path, "second");
  EXPECT_EQ(ReadFileToString(path), "second");
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    EXPECT_FALSE(IsTemporaryPath(entry.path())) << entry.path();
    ++files;
  }
  EXPECT_EQ(files, 1);
}

TEST(FileUtilTest, UncommittedAtomicFileLeavesTheOldFileIntact) {
  const auto dir = testing::MakeTempDir("uncommitted");
  const auto path = dir / "image.png";
  WriteFileAtomic(path, "good");
  {
    AtomicFile file(path);
    EXPECT_EQ(file.temp_path().extension(), ".png");
    WriteFileAtomic(file.temp_path(), "half-written");
    // Destroyed without Commit(), as when a stage throws midway.
  }
  EXPECT_EQ(ReadFileToString(path), "good");
  for (const auto& entry : fs::directory_iterator(dir)) {
    EXPECT_FALSE(IsTemporaryPath(entry.path())) << entry.path();
  }
}

TEST(FileUtilTest, Sha256MatchesKnownVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const auto dir = testing::MakeTempDir("sha");
  WriteFileAtomic(dir / "abc", "abc");
  EXPECT_EQ(Sha256OfFile(dir / "abc"), Sha256Hex("abc"));
}

TEST(FileUtilTest, ErrorsNameTheFile) {
  try {
    ReadFileToString("/nonexistent/headfit/file.txt");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/headfit/file.txt"), std::string::npos);
  }
  const auto dir = testing::MakeTempDir("json");
  WriteFileAtomic(dir / "bad.json", "{\"a\": ");
  try {
    ReadJsonFile(dir / "bad.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
  }
}

}  // namespace
}  // namespace headfit
