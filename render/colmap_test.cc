// The committed sample photos: they regenerate bit-identically from the
// script, and COLMAP (Debian's, CPU only) registers every view of this
// 12-view ring of the sample model, since synthetic photos are only useful
// if structure from motion works on them as on real photos. Slow.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

namespace fs = std::filesystem;

int RunShell(const std::string& command, const fs::path& log) {
  const std::string full =
      "QT_QPA_PLATFORM=offscreen " + command + " > '" + log.string() + "' 2>&1";
  return std::system(full.c_str());
}

// Registered images per reconstruction under sparse/ (via TXT export).
std::vector<int> RegisteredImages(const fs::path& sparse, const fs::path& work) {
  std::vector<int> counts;
  for (int m = 0; fs::exists(sparse / std::to_string(m)); ++m) {
    const fs::path txt = work / ("txt" + std::to_string(m));
    fs::create_directories(txt);
    if (RunShell("colmap model_converter --input_path " + (sparse / std::to_string(m)).string() +
                     " --output_path " + txt.string() + " --output_type TXT",
                 work / "convert.log") != 0) {
      ADD_FAILURE() << "colmap model_converter failed";
      return counts;
    }
    // After the comment header, two lines per image: the pose line, then
    // its 2D points (possibly an empty line).
    std::istringstream lines(ReadFileToString(txt / "images.txt"));
    std::string line;
    int images = 0;
    bool header = true;
    int row = 0;
    while (std::getline(lines, line)) {
      if (header && !line.empty() && line[0] == '#') continue;
      header = false;
      if (row++ % 2 == 0 && !line.empty()) ++images;
    }
    counts.push_back(images);
  }
  return counts;
}

bool HaveColmap() { return std::system("colmap -h > /dev/null 2>&1") == 0; }

// scripts/make_sample_photos.sh reproduces sample_data/photos/ exactly.
TEST(SamplePhotosTest, RegenerateBitIdentically) {
  const fs::path photos = testing::SourceDir() / "sample_data" / "photos";
  ASSERT_TRUE(fs::exists(photos / "truth.json")) << "sample_data/photos is part of the repo";
  const fs::path work = testing::MakeTempDir("sample-photos");
  const std::string command =
      "HEADFIT='" + std::string(HEADFIT_BINARY) + "' '" +
      (testing::SourceDir() / "scripts" / "make_sample_photos.sh").string() + "' '" +
      (work / "photos").string() + "'";
  ASSERT_EQ(RunShell(command, work / "synth.log"), 0) << ReadFileToString(work / "synth.log");
  int compared = 0;
  for (const auto& entry : fs::directory_iterator(photos)) {
    const std::string name = entry.path().filename().string();
    if (name == "truth.json") continue;
    ASSERT_TRUE(fs::exists(work / "photos" / name)) << name;
    EXPECT_EQ(Sha256OfFile(entry.path()), Sha256OfFile(work / "photos" / name)) << name;
    ++compared;
  }
  EXPECT_EQ(compared, 12 + 12 + 2);  // views, .pts annotations, truth.obj, intrinsics.json
  // truth.json differs only in where the model is relative to the photos.
  Json committed = ReadJsonFile(photos / "truth.json");
  Json fresh = ReadJsonFile(work / "photos" / "truth.json");
  committed.erase("model_from_truth_dir");
  fresh.erase("model_from_truth_dir");
  EXPECT_EQ(committed, fresh);
  fs::remove_all(work);
}

// COLMAP registers every view of the sample photos (a 12-view ring of the
// sample model) in a single reconstruction.
TEST(ColmapTest, RegistersEveryViewOfTheSamplePhotos) {
  const fs::path photos = testing::SourceDir() / "sample_data" / "photos";
  ASSERT_TRUE(fs::exists(photos / "truth.json")) << "sample_data/photos is part of the repo";
  if (!HaveColmap()) {
    if (testing::RunningUnderCi()) FAIL() << "CI=true but colmap is not installed";
    GTEST_SKIP() << "colmap not installed";
  }
  const fs::path work = testing::MakeTempDir("colmap");
  // Only the photos (COLMAP would try to read every file in the folder).
  const fs::path images = work / "images";
  fs::create_directories(images);
  for (const auto& entry : fs::directory_iterator(photos)) {
    if (entry.path().extension() == ".png")
      fs::copy_file(entry.path(), images / entry.path().filename());
  }
  auto start = std::chrono::steady_clock::now();
  auto seconds = [&start] {
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    start = std::chrono::steady_clock::now();
    return s;
  };
  const Json truth = ReadJsonFile(photos / "truth.json");
  const Json& view = truth["views"]["view_000.png"];
  // COLMAP puts pixel centres at +0.5 (its origin is the image corner).
  std::ostringstream params;
  params.precision(17);
  params << view["fx"].get<double>() << "," << view["fy"].get<double>() << ","
         << view["cx"].get<double>() + 0.5 << "," << view["cy"].get<double>() + 0.5;
  const std::string db = (work / "database.db").string();
  ASSERT_EQ(
      RunShell("colmap feature_extractor --database_path " + db + " --image_path " +
                   images.string() +
                   " --ImageReader.camera_model PINHOLE "
                   "--ImageReader.single_camera 1"
                   " --ImageReader.camera_params " +
                   params.str() + " --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2",
               work / "extract.log"),
      0)
      << ReadFileToString(work / "extract.log");
  const double extract_s = seconds();
  ASSERT_EQ(RunShell("colmap exhaustive_matcher --database_path " + db +
                         " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2",
                     work / "match.log"),
            0)
      << ReadFileToString(work / "match.log");
  const double match_s = seconds();
  fs::create_directories(work / "sparse");
  ASSERT_EQ(RunShell("colmap mapper --database_path " + db + " --image_path " + images.string() +
                         " --output_path " + (work / "sparse").string() +
                         " --Mapper.num_threads 2 --Mapper.ba_refine_focal_length 0"
                         " --Mapper.ba_refine_principal_point 0 "
                         "--Mapper.ba_refine_extra_params 0",
                     work / "map.log"),
            0)
      << ReadFileToString(work / "map.log");
  const double map_s = seconds();
  const std::vector<int> counts = RegisteredImages(work / "sparse", work);
  ASSERT_FALSE(counts.empty()) << ReadFileToString(work / "map.log");
  const int views = static_cast<int>(truth["views"].size());
  std::cout << "colmap: reconstructions " << counts.size() << ", registered " << counts[0] << "/"
            << views << "; extract " << extract_s << " s, match " << match_s << " s, map " << map_s
            << " s\n";
  EXPECT_EQ(counts.size(), 1u) << "COLMAP split the ring into several models";
  EXPECT_EQ(counts[0], views);
  fs::remove_all(work);
}

}  // namespace
}  // namespace headfit
