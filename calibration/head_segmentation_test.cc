#include "calibration/head_segmentation.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "core/config.h"
#include "core/error.h"
#include "core/file_util.h"
#include "core/mesh.h"
#include "core/testing.h"
#include "models/model.h"
#include "render/camera.h"
#include "render/image_codec.h"
#include "render/rasterizer.h"
#include "render/renderer.h"
#include "render/rig.h"
#include "render/synth.h"

namespace headfit {
namespace {

namespace fs = std::filesystem;

struct MaskScore {
  double iou = 0;
  double outline_px = 0;  // symmetric mean distance between the outlines
};

// Pixels of `mask` with a 4-neighbour outside it (or on the image border).
cv::Mat Outline(const cv::Mat& mask) {
  cv::Mat eroded;
  cv::erode(mask, eroded, cv::getStructuringElement(cv::MORPH_CROSS, cv::Size(3, 3)),
            cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  return mask & ~eroded;
}

// Mean distance from the outline pixels of `from` to the nearest outline
// pixel of `to`.
double MeanOutlineDistance(const cv::Mat& from, const cv::Mat& to) {
  cv::Mat distance;
  cv::distanceTransform(~Outline(to), distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  return cv::mean(distance, Outline(from))[0];
}

MaskScore Score(const cv::Mat& mask, const cv::Mat& truth) {
  MaskScore score;
  const double both = cv::countNonZero(mask & truth);
  const double either = cv::countNonZero(mask | truth);
  score.iou = either > 0 ? both / either : 0;
  score.outline_px = 0.5 * (MeanOutlineDistance(mask, truth) + MeanOutlineDistance(truth, mask));
  return score;
}

cv::Mat CoverageMask(const RasterBuffers& buffers) {
  cv::Mat mask(buffers.height, buffers.width, CV_8U, cv::Scalar(0));
  for (int y = 0; y < buffers.height; ++y) {
    for (int x = 0; x < buffers.width; ++x) {
      if (buffers.Covered(x, y)) mask.at<uchar>(y, x) = 255;
    }
  }
  return mask;
}

cv::Mat ToBgr(const Image& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// A view of the sample model rendered as `headfit synth` does (3x3
// supersampling, noise), its true coverage and its visible landmarks.
struct RenderedView {
  cv::Mat bgr;
  cv::Mat truth;
  ImageLandmarks landmarks;
};

RenderedView RenderSampleHead(double azimuth_deg) {
  const auto model = LoadModel(testing::SourceDir() / "sample_data" / "model");
  const Vertices vertices = model->Evaluate(RandomAlpha(*model, 3, 0.2, 0.8));
  RigOptions rig;
  rig.views = 1;
  rig.ring_half_angle_deg = 0;  // one view at the face direction ...
  PinholeCamera camera = MakeRig(rig, vertices, model->Frame())[0].camera;
  // ... turned about the model's up axis through the head centre.
  const Eigen::Vector3d centre =
      0.5 * (vertices.colwise().minCoeff().transpose() + vertices.colwise().maxCoeff().transpose());
  const Eigen::Vector3d up = model->Frame().up;
  const Eigen::Vector3d eye = camera.Center();
  const Eigen::Vector3d offset = eye - centre;
  const double angle = azimuth_deg * M_PI / 180.0;
  const Eigen::Vector3d turned = std::cos(angle) * offset + std::sin(angle) * up.cross(offset) +
                                 (1 - std::cos(angle)) * up.dot(offset) * up;
  camera.camera_from_world = LookAt(centre + turned, centre, up);
  RenderOptions render;
  render.noise_sigma = 1.0;
  HeadAppearance appearance(*model, AppearanceOptions{});
  const RenderResult result =
      RenderHead(camera, vertices, model->GetFaces(), appearance, model->Frame(), render, 0);
  RenderedView view;
  view.bgr = ToBgr(result.image);
  view.truth = CoverageMask(result.buffers);
  for (const auto& point : ProjectLandmarks(model->Landmarks(), vertices, model->GetFaces(), camera,
                                            result.buffers, 0.01)) {
    if (point.visible) view.landmarks.points[point.ibug_index - 1] = Landmark2d{point.pixel, 1.0};
  }
  return view;
}

class RenderedHeadTest : public ::testing::TestWithParam<double> {};

TEST_P(RenderedHeadTest, MaskMatchesTheTrueCoverage) {
  const RenderedView view = RenderSampleHead(GetParam());
  ASSERT_GE(view.landmarks.NumFound(), 30);
  const auto start = std::chrono::steady_clock::now();
  const cv::Mat mask = SegmentHead(view.bgr, view.landmarks, HeadSegmentationOptions{});
  const double seconds = SecondsSince(start);
  ASSERT_FALSE(mask.empty());
  ASSERT_EQ(mask.size(), view.bgr.size());
  ASSERT_EQ(mask.type(), CV_8U);
  const MaskScore score = Score(mask, view.truth);
  std::printf("azimuth %.0f deg: IoU %.4f, outline %.3f px, %.3f s\n", GetParam(), score.iou,
              score.outline_px, seconds);
  EXPECT_GE(score.iou, 0.98);
  EXPECT_LE(score.outline_px, 1.5);
  // Binary, and one region without holes.
  EXPECT_EQ(cv::countNonZero(mask == 0) + cv::countNonZero(mask == 255), mask.total());
  cv::Mat labels;
  EXPECT_EQ(cv::connectedComponents(mask, labels, 8), 2);
  EXPECT_EQ(cv::connectedComponents(~mask, labels, 4), 2);
}

INSTANTIATE_TEST_SUITE_P(FrontalAndSide, RenderedHeadTest, ::testing::Values(0.0, 70.0));

// The 12 shipped sample photos against their truth mesh.
TEST(HeadSegmentationTest, SamplePhotosMatchTheTruthMesh) {
  const fs::path photos = testing::SourceDir() / "sample_data" / "photos";
  const Json truth = ReadJsonFile(photos / "truth.json");
  const Mesh mesh = ReadMesh(photos / "truth.obj");
  const auto landmarks = ReadTruthLandmarks(photos / "truth.json");
  const int width = truth.at("image_size")[0].get<int>();
  const int height = truth.at("image_size")[1].get<int>();
  double worst_iou = 1, worst_outline = 0, total_seconds = 0;
  int views = 0;
  for (const auto& [name, entry] : truth.at("views").items()) {
    Json camera_json = entry;
    camera_json["width"] = width;
    camera_json["height"] = height;
    const PinholeCamera camera = PinholeCamera::FromJson(camera_json, name);
    RasterOptions raster;
    const cv::Mat truth_mask = CoverageMask(Rasterize(camera, mesh.vertices, mesh.faces, raster));
    const cv::Mat photo = ReadBgrImage(photos / name);
    const auto start = std::chrono::steady_clock::now();
    const cv::Mat mask = SegmentHead(photo, landmarks.at(name), HeadSegmentationOptions{});
    total_seconds += SecondsSince(start);
    ASSERT_FALSE(mask.empty()) << name;
    const MaskScore score = Score(mask, truth_mask);
    std::printf("%s: IoU %.4f, outline %.3f px\n", name.c_str(), score.iou, score.outline_px);
    EXPECT_GE(score.iou, 0.98) << name;
    EXPECT_LE(score.outline_px, 1.5) << name;
    worst_iou = std::min(worst_iou, score.iou);
    worst_outline = std::max(worst_outline, score.outline_px);
    ++views;
  }
  EXPECT_EQ(views, 12);
  std::printf("sample photos: worst IoU %.4f, worst outline %.3f px, %.3f s per photo\n", worst_iou,
              worst_outline, total_seconds / std::max(views, 1));
}

TEST(HeadSegmentationTest, TooFewLandmarksGiveNoMask) {
  cv::Mat photo(240, 320, CV_8UC3, cv::Scalar(120, 130, 140));
  cv::circle(photo, cv::Point(160, 120), 60, cv::Scalar(90, 140, 220), cv::FILLED);
  ImageLandmarks landmarks;
  for (int i = 0; i < kMinSegmentationLandmarks - 1; ++i) {
    landmarks.points[i] = Landmark2d{{140.0 + 4 * i, 110.0 + (i % 3) * 10}, 1.0};
  }
  EXPECT_TRUE(SegmentHead(photo, landmarks, HeadSegmentationOptions{}).empty());
  EXPECT_TRUE(SegmentHead(photo, ImageLandmarks{}, HeadSegmentationOptions{}).empty());
}

// A disc on a plain backdrop with landmarks inside it: the mask is the disc,
// and a second disc apart from the face is dropped.
TEST(HeadSegmentationTest, KeepsOnlyTheRegionOfTheFace) {
  cv::Mat photo(480, 640, CV_8UC3, cv::Scalar(150, 140, 130));
  cv::circle(photo, cv::Point(300, 250), 110, cv::Scalar(80, 120, 200), cv::FILLED);
  cv::circle(photo, cv::Point(560, 80), 30, cv::Scalar(80, 120, 200), cv::FILLED);
  cv::Mat truth(photo.size(), CV_8U, cv::Scalar(0));
  cv::circle(truth, cv::Point(300, 250), 110, cv::Scalar(255), cv::FILLED);
  ImageLandmarks landmarks;
  for (int i = 0; i < kNumLandmarks; ++i) {
    const double t = 2 * M_PI * i / kNumLandmarks;
    const double r = 40 + 15 * (i % 3);
    landmarks.points[i] = Landmark2d{{300 + r * std::cos(t), 280 + 0.8 * r * std::sin(t)}, 1.0};
  }
  const cv::Mat mask = SegmentHead(photo, landmarks, HeadSegmentationOptions{});
  ASSERT_FALSE(mask.empty());
  EXPECT_EQ(mask.at<uchar>(80, 560), 0);
  const MaskScore score = Score(mask, truth);
  EXPECT_GE(score.iou, 0.98);
  EXPECT_LE(score.outline_px, 1.0);
}

// Head-coloured everywhere left of x = 400, up to the top of the photo: the
// cut can only follow the probable region's edge above the face, which is
// no outline, so there is no mask.
TEST(HeadSegmentationTest, NoMaskWhenTheCutFollowsTheSeedRegion) {
  cv::Mat photo(480, 640, CV_8UC3, cv::Scalar(150, 140, 130));
  photo.colRange(0, 400).setTo(cv::Scalar(80, 120, 200));
  ImageLandmarks landmarks;
  for (int i = 0; i < kNumLandmarks; ++i) {
    const double t = 2 * M_PI * i / kNumLandmarks;
    landmarks.points[i] = Landmark2d{{200 + 50 * std::cos(t), 300 + 50 * std::sin(t)}, 1.0};
  }
  EXPECT_TRUE(SegmentHead(photo, landmarks, HeadSegmentationOptions{}).empty());
  // The same seeds on a head-sized disc give a mask.
  photo.setTo(cv::Scalar(150, 140, 130));
  cv::circle(photo, cv::Point(200, 280), 100, cv::Scalar(80, 120, 200), cv::FILLED);
  EXPECT_FALSE(SegmentHead(photo, landmarks, HeadSegmentationOptions{}).empty());
}

TEST(HeadSegmentationTest, OptionsCheckNamesTheKey) {
  EXPECT_NO_THROW(HeadSegmentationOptions{}.Check());
  auto expect_key = [](HeadSegmentationOptions options, const std::string& key) {
    try {
      options.Check();
      ADD_FAILURE() << "no error for " << key;
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find(key), std::string::npos) << error.what();
    }
  };
  HeadSegmentationOptions options;
  options.working_side_px = 8;
  expect_key(options, "landmarks.silhouette_working_side_px");
  options = {};
  options.iterations = 0;
  expect_key(options, "landmarks.silhouette_iterations");
  options = {};
  options.band_px = 0;
  expect_key(options, "landmarks.silhouette_band_px");
}

TEST(HeadSegmentationTest, OptionsFromTheDefaultConfig) {
  Config config = Config::Load(DefaultConfigPath(), std::nullopt, {});
  const HeadSegmentationOptions defaults = HeadSegmentationOptions::FromConfig(config);
  EXPECT_TRUE(defaults.enabled);
  EXPECT_EQ(defaults.working_side_px, HeadSegmentationOptions{}.working_side_px);
  EXPECT_EQ(defaults.iterations, HeadSegmentationOptions{}.iterations);
  EXPECT_EQ(defaults.band_px, HeadSegmentationOptions{}.band_px);
  config.ApplyOverride("landmarks.silhouette=false");
  EXPECT_FALSE(HeadSegmentationOptions::FromConfig(config).enabled);
  config.ApplyOverride("landmarks.silhouette_iterations=0");
  EXPECT_THROW(HeadSegmentationOptions::FromConfig(config), InputError);
}

TEST(HeadSegmentationTest, LandmarksFileWithAndWithoutSilhouette) {
  const fs::path dir = testing::MakeTempDir("silhouette_json");
  ImageLandmarks with;
  with.backend = "truth";
  for (int i = 0; i < kNumLandmarks; ++i) with.points[i] = Landmark2d{{i * 1.5, i * 0.5}, 1.0};
  with.silhouette = "silhouettes/view_000.png";
  ImageLandmarks without = with;
  without.silhouette.clear();
  Json images = {{"view_000.png", LandmarksToJson(with)},
                 {"view_001.png", LandmarksToJson(without)}};
  EXPECT_EQ(images["view_000.png"]["silhouette"], "silhouettes/view_000.png");
  EXPECT_FALSE(images["view_001.png"].contains("silhouette"));
  WriteJsonFile(dir / "landmarks.json",
                Json{{"format", "headfit-landmarks/1"}, {"images", images}});
  const auto read = ReadLandmarksFile(dir / "landmarks.json");
  EXPECT_EQ(read.at("view_000.png").silhouette, "silhouettes/view_000.png");
  EXPECT_EQ(read.at("view_000.png").NumFound(), kNumLandmarks);
  EXPECT_TRUE(read.at("view_001.png").silhouette.empty());
  EXPECT_EQ(read.at("view_001.png").NumFound(), kNumLandmarks);
  // Not a path: an error naming the file and the field.
  images["view_001.png"]["silhouette"] = 3;
  WriteJsonFile(dir / "bad.json",
                Json{{"format", "headfit-image-landmarks/1"}, {"images", images}});
  try {
    ReadLandmarksFile(dir / "bad.json");
    ADD_FAILURE() << "a non-string silhouette was accepted";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("bad.json"), std::string::npos) << message;
    EXPECT_NE(message.find("silhouette"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace headfit
