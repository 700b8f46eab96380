// Photos stored turned, as phones save portrait shots (pixels turned, EXIF
// Orientation 2..8), are used upright by every stage: the landmarks are
// detected on the upright image, COLMAP and the overlays see the same
// upright pixels. OrientationTest runs in the default suite (ingest and
// landmarks on four photos); OrientationSlowTest runs the whole chain for
// the sample set turned 90, 180 and 270 degrees and compares the parameters
// with the upright set's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <cstdio>
#include <string>
#include <vector>

#include "calibration/landmarks.h"
#include "core/file_util.h"
#include "core/testing.h"
#include "render/image_codec.h"
#include "tests/test_util.h"

namespace headfit {
namespace {

fs::path SamplePhotos() { return testing::SourceDir() / "sample_data" / "photos"; }

std::string ViewName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "view_%03d", index);
  return name;
}

// Writes the sample views `views` into `dir` as JPEGs stored the way
// `orientation_of(i)` says (pixels turned, the EXIF tag set), with the
// sidecar and truth; .pts annotations only with `annotations`. Returns the
// upright pixels each JPEG decodes to once turned (JPEG coding is lossy,
// so those are the reference, not the PNG).
std::vector<cv::Mat> WriteTurnedSet(const fs::path& dir, const std::vector<int>& views,
                                    const std::vector<int>& orientations, bool annotations) {
  fs::create_directories(dir);
  std::vector<cv::Mat> upright;
  for (size_t k = 0; k < views.size(); ++k) {
    const std::string name = ViewName(views[k]);
    const cv::Mat png = ReadBgrImage(SamplePhotos() / (name + ".png"));
    std::string jpeg = EncodeJpeg(StoredFromUpright(png, orientations[k]), 95);
    if (orientations[k] != 1) jpeg = testing::WithExifOrientation(jpeg, orientations[k]);
    WriteFileAtomic(dir / (name + ".jpg"), jpeg);
    const cv::Mat stored = DecodeImage(jpeg, name, PixelFormat::kBgr).pixels;
    upright.push_back(UprightFromStored(stored, orientations[k]));
    if (annotations) fs::copy_file(SamplePhotos() / (name + ".pts"), dir / (name + ".pts"));
  }
  // The sidecar names the .png files; the same cameras under the .jpg names.
  Json sidecar = ReadJsonFile(SamplePhotos() / "intrinsics.json");
  Json renamed = Json::object();
  for (const auto& [name, camera] : sidecar["images"].items()) {
    renamed[fs::path(name).replace_extension(".jpg").string()] = camera;
  }
  sidecar["images"] = renamed;
  WriteFileAtomic(dir / "intrinsics.json", sidecar.dump(2));
  return upright;
}

double MaxAbsDifference(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return 1e9;
  return cv::norm(a, b, cv::NORM_INF);
}

TEST(OrientationTest, TurnedPhotosAreDetectedUpright) {
  // Four near-frontal views (dlib finds the rendered face up to about 33
  // degrees), three of them stored turned: 90 degrees clockwise (6), 180
  // (3) and 90 counterclockwise (8). Without turning them, dlib finds no
  // face in those three.
  const fs::path root = testing::MakeTempDir("orientation");
  const std::vector<int> views = {4, 5, 6, 7};
  const std::vector<int> orientations = {1, 6, 3, 8};
  const std::vector<cv::Mat> upright =
      WriteTurnedSet(root / "photos", views, orientations, /*annotations=*/false);
  const auto run = testing::RunHeadfitProcess(
      {"run", (root / "photos").string(), "-o", (root / "work").string(), "--to", "landmarks",
       "-q", "--set", "landmarks.backend=dlib", "--set", "landmarks.neighbour_fallback=false"});
  ASSERT_EQ(run.exit_code, 0) << run.err;

  const Json images = ReadJsonFile(root / "work" / "ingest" / "images.json");
  const fs::path image_dir = images["image_dir"].get<std::string>();
  EXPECT_EQ(image_dir, fs::absolute(root / "work" / "ingest" / "images").lexically_normal());
  const Json landmarks = ReadJsonFile(root / "work" / "landmarks" / "landmarks.json");
  for (size_t k = 0; k < views.size(); ++k) {
    const std::string name = ViewName(views[k]) + ".jpg";
    SCOPED_TRACE(name + ", orientation " + std::to_string(orientations[k]));
    const Json* record = nullptr;
    for (const Json& r : images["images"]) {
      if (r["name"] == name) record = &r;
    }
    ASSERT_NE(record, nullptr);
    EXPECT_EQ((*record)["orientation"], orientations[k]);
    EXPECT_EQ((*record)["width"], 1024);
    EXPECT_EQ((*record)["height"], 768);
    EXPECT_EQ((*record)["upright_copy"], orientations[k] != 1);
    EXPECT_EQ((*record)["source_path"],
              fs::absolute(root / "photos" / name).lexically_normal().string());
    // Every photo is in the image folder, upright: the turned ones as
    // copies, exactly the pixels of the photo turned; the others linked.
    const fs::path in_dir = (*record)["path"].get<std::string>();
    EXPECT_EQ(in_dir, image_dir / name);
    EXPECT_EQ(fs::is_symlink(in_dir), orientations[k] == 1);
    EXPECT_EQ(MaxAbsDifference(ReadBgrImage(in_dir), upright[k]), 0);

    // dlib's points on the upright photo, against the renderer's exact ones.
    const Json& found = landmarks["images"][name];
    ASSERT_EQ(found["backend"], "dlib");
    ASSERT_EQ(found["num_found"], 68) << found.dump();
    const ImageLandmarks truth = ReadAnnotationFile(SamplePhotos() / (ViewName(views[k]) + ".pts"));
    std::vector<double> errors;
    for (int i = 0; i < 68; ++i) {
      if (!truth.points[i]) continue;
      const Json& p = found["landmarks"][i];
      errors.push_back(std::hypot(p[0].get<double>() - truth.points[i]->xy.x(),
                                  p[1].get<double>() - truth.points[i]->xy.y()));
    }
    ASSERT_GT(errors.size(), 40u);
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    // dlib on these renders: a median of 7-9 px (README); a face found in
    // stored, turned pixels would be hundreds of pixels off.
    EXPECT_LT(errors[errors.size() / 2], 20.0);
    // The overlay is drawn over the upright photo.
    const cv::Mat overlay = ReadBgrImage(root / "work" / "landmarks" / "overlays" /
                                         (ViewName(views[k]) + ".jpg"));
    EXPECT_EQ(overlay.cols, 1024);
    EXPECT_EQ(overlay.rows, 768);
  }
}

TEST(OrientationTest, UprightSetsUseThePhotoFolder) {
  const fs::path root = testing::MakeTempDir("orientation-none");
  WriteTurnedSet(root / "photos", {5, 6}, {1, 1}, /*annotations=*/true);
  const auto run = testing::RunHeadfitProcess(
      {"run", (root / "photos").string(), "-o", (root / "work").string(), "--to", "ingest", "-q"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const Json images = ReadJsonFile(root / "work" / "ingest" / "images.json");
  EXPECT_EQ(images["image_dir"], images["photos_dir"]);
  EXPECT_FALSE(fs::exists(root / "work" / "ingest" / "images"));
  for (const Json& record : images["images"]) EXPECT_EQ(record["path"], record["source_path"]);
}

// The whole chain on the shipped set stored turned: the same parameters as
// the same pixels stored upright, within COLMAP's run-to-run spread.
class OrientationSlowTest : public ::testing::TestWithParam<int> {};

TEST_P(OrientationSlowTest, SameParametersAsUpright) {
  const int orientation = GetParam();
  const fs::path root = testing::MakeTempDir("orientation-" + std::to_string(orientation));
  std::vector<int> views;
  for (int i = 0; i < 12; ++i) views.push_back(i);
  const std::vector<cv::Mat> upright_pixels =
      WriteTurnedSet(root / "turned", views, std::vector<int>(12, orientation), true);
  // The reference: the very pixels the turned JPEGs hold, stored upright
  // (lossless), so that only COLMAP's run-to-run spread separates the two.
  fs::create_directories(root / "upright");
  for (int i : views) {
    WriteImageAtomic(root / "upright" / (ViewName(i) + ".png"), upright_pixels[i]);
    fs::copy_file(SamplePhotos() / (ViewName(i) + ".pts"), root / "upright" / (ViewName(i) + ".pts"));
  }
  fs::copy_file(SamplePhotos() / "intrinsics.json", root / "upright" / "intrinsics.json");
  std::map<std::string, Json> params;
  for (const char* set : {"upright", "turned"}) {
    const auto run = testing::RunHeadfitProcess({"run", (root / set).string(), "-o",
                                                 (root / (std::string(set) + "_work")).string(),
                                                 "-q"});
    ASSERT_EQ(run.exit_code, 0) << set << ": " << run.err;
    params[set] = ReadJsonFile(root / (std::string(set) + "_work") / "fit" / "params.json");
    const auto eval = testing::RunHeadfitProcess(
        {"eval", (root / (std::string(set) + "_work")).string(), "--truth",
         (SamplePhotos() / "truth.json").string(), "-q"});
    ASSERT_EQ(eval.exit_code, 0) << eval.err;
    const Json result = ReadJsonFile(root / (std::string(set) + "_work") / "eval.json");
    std::printf("[orientation %d, %s] param_mae %.4f\n", orientation, set,
                result["param_mae"].get<double>());
    EXPECT_LE(result["param_mae"].get<double>(), 0.05) << set;
  }
  const Json& upright = params["upright"]["params"];
  const Json& turned = params["turned"]["params"];
  ASSERT_EQ(upright.size(), turned.size());
  double largest = 0;
  for (const auto& [name, value] : upright.items()) {
    largest = std::max(largest, std::abs(value.get<double>() - turned.at(name).get<double>()));
  }
  std::printf("[orientation %d] largest parameter difference %.4f\n", orientation, largest);
  // Two runs on the same pixels differ by up to 0.06 in a parameter
  // (COLMAP's matching is not repeatable: issue 30); ear-size, chin-width,
  // head-length and nose-tip-angle move most.
  EXPECT_LE(largest, 0.08);
}

INSTANTIATE_TEST_SUITE_P(Turned, OrientationSlowTest, ::testing::Values(6, 3, 8));

}  // namespace
}  // namespace headfit
