#include "pipeline/workspace.h"

#include <dlib/image_io.h>
#include <dlib/opencv/cv_image.h>
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "core/error.h"
#include "core/testing.h"
#include "pipeline/image_info.h"
#include "render/image_codec.h"

namespace headfit {
namespace {

void WritePhoto(const fs::path& path, int seed) {
  cv::Mat image(48, 64, CV_8UC3);
  cv::randu(image, cv::Scalar::all(seed), cv::Scalar::all(seed + 100));
  if (path.extension() == ".png") {
    WriteImageAtomic(path, image);
  } else {  // headfit writes PNG only; dlib encodes the JPEGs (b.JPG)
    dlib::save_jpeg(dlib::cv_image<dlib::bgr_pixel>(image), path.string(), 95);
  }
}

class WorkspaceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = testing::MakeTempDir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    photos_ = root_ / "photos";
    work_ = root_ / "work";
    fs::create_directories(photos_);
    WritePhoto(photos_ / "a.png", 1);
    WritePhoto(photos_ / "b.JPG", 2);
    WriteWorkspaceInfo(work_, {photos_, DefaultModelPath()});
    config_ = Config::Load(DefaultConfigPath(), std::nullopt, {});
  }
  fs::path root_, photos_, work_;
  Config config_;
};

TEST_F(WorkspaceTest, SecondRunSkipsAndForceReruns) {
  EXPECT_FALSE(RunStage(work_, "ingest", config_, false).skipped);
  EXPECT_EQ(WhyStale(work_, "ingest", config_), "");
  EXPECT_TRUE(RunStage(work_, "ingest", config_, false).skipped);
  EXPECT_FALSE(RunStage(work_, "ingest", config_, true).skipped);
  const Json manifest = ReadJsonFile(work_ / "ingest" / "manifest.json");
  EXPECT_EQ(manifest["status"], "done");
  EXPECT_EQ(manifest["inputs"].size(), 2u);
  EXPECT_TRUE(fs::exists(work_ / "ingest" / "log.txt"));
  const Json images = ReadJsonFile(work_ / "ingest" / "images.json");
  ASSERT_EQ(images["images"].size(), 2u);
  EXPECT_EQ(images["images"][0]["width"], 64);
  EXPECT_EQ(images["images"][1]["height"], 48);
}

TEST_F(WorkspaceTest, ChangedOptionInputOrListingMakesTheStageStale) {
  RunStage(work_, "ingest", config_, false);
  Config changed = config_;
  changed.ApplyOverride("ingest.min_images=1");
  EXPECT_EQ(WhyStale(work_, "ingest", changed), "options changed");
  changed.ApplyOverride("model.lad_sex=male");  // every stage depends on the model options
  EXPECT_EQ(WhyStale(work_, "ingest", changed), "options changed");

  WritePhoto(photos_ / "a.png", 50);
  EXPECT_NE(WhyStale(work_, "ingest", config_).find("changed"), std::string::npos);
  RunStage(work_, "ingest", config_, false);
  WritePhoto(photos_ / "c.png", 9);
  EXPECT_EQ(WhyStale(work_, "ingest", config_), "the photo folder changed");
}

TEST_F(WorkspaceTest, InterruptedOrFailedStageIsNotTrusted) {
  RunStage(work_, "ingest", config_, false);
  Json manifest = ReadJsonFile(work_ / "ingest" / "manifest.json");
  manifest["status"] = "running";  // as left by a killed process
  WriteJsonFile(work_ / "ingest" / "manifest.json", manifest);
  EXPECT_NE(WhyStale(work_, "ingest", config_).find("did not finish"), std::string::npos);

  fs::remove(photos_ / "a.png");
  fs::remove(photos_ / "b.JPG");
  EXPECT_THROW(RunStage(work_, "ingest", config_, false), InputError);
  EXPECT_EQ(ReadJsonFile(work_ / "ingest" / "manifest.json")["status"], "failed");
  EXPECT_NE(WhyStale(work_, "ingest", config_), "");
}

TEST_F(WorkspaceTest, BadPhotosAreSkippedByName) {
  WritePhoto(photos_ / "c.png", 3);
  WriteFileAtomic(photos_ / "zero.jpg", "");
  WriteFileAtomic(photos_ / "notes.png", "this is text");
  const std::string good = ReadFileToString(photos_ / "c.png");
  WriteFileAtomic(photos_ / "truncated.png", good.substr(0, good.size() / 2));
  fs::copy_file(photos_ / "c.png", photos_ / "copy.png");
  RunStage(work_, "ingest", config_, false);
  const Json images = ReadJsonFile(work_ / "ingest" / "images.json");
  EXPECT_EQ(images["images"].size(), 3u);
  ASSERT_EQ(images["skipped"].size(), 4u);
  for (const Json& skipped : images["skipped"]) {
    EXPECT_NE(skipped["reason"].get<std::string>().find(skipped["name"].get<std::string>()),
              std::string::npos);
  }
}

TEST_F(WorkspaceTest, UpstreamOutputRequiresACompletedStage) {
  StageContext context;
  context.stage = "landmarks";
  context.work_dir = work_;
  EXPECT_THROW(context.UpstreamOutput("ingest", "images.json"), StageError);
  RunStage(work_, "ingest", config_, false);
  EXPECT_EQ(context.UpstreamOutput("ingest", "images.json"), work_ / "ingest" / "images.json");
  EXPECT_EQ(context.inputs.size(), 1u);
}

TEST(ImageInfoTest, HeaderSizeIsReadWithoutDecoding) {
  // A PNG header that claims 20000 x 20000 pixels and nothing else.
  std::string png("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\0\x4e\x20\0\0\x4e\x20", 24);
  const ImageHeader header = ParseImageHeader(png, "huge.png");
  EXPECT_EQ(header.width, 20000);
  EXPECT_EQ(header.height, 20000);
  EXPECT_THROW(ParseImageHeader("", "empty.jpg"), InputError);
  EXPECT_THROW(ParseImageHeader("hello", "text.png"), InputError);
  EXPECT_THROW(ParseImageHeader(std::string("\xff\xd8\xff\xe0\x00\x10", 6), "cut.jpg"), InputError);
  EXPECT_EQ(ParseImageHeader("P6\n# c\n640 480\n255\n", "a.ppm").width, 640);
}

TEST(ImageInfoTest, ExifFocalLengthIsConvertedToPixels) {
  // A minimal little-endian EXIF block: IFD0 -> ExifIFD with FocalLength
  // 50/1 mm, FocalPlaneXResolution 100/1 per cm (unit 3), and 35mm 75.
  std::string tiff = std::string("II*\0\x08\0\0\0", 8);
  auto u16 = [&](uint16_t v) {
    tiff += char(v & 255);
    tiff += char(v >> 8);
  };
  auto u32 = [&](uint32_t v) {
    u16(v & 0xffff);
    u16(v >> 16);
  };
  u16(1);  // IFD0: one entry, ExifIFD pointer
  u16(0x8769);
  u16(4);
  u32(1);
  u32(26);
  u32(0);
  // ExifIFD at 26: 4 entries, then rationals at 26 + 2 + 48 + 4 = 80.
  u16(4);
  u16(0x920A);
  u16(5);
  u32(1);
  u32(80);
  u16(0xA20E);
  u16(5);
  u32(1);
  u32(88);
  u16(0xA210);
  u16(3);
  u32(1);
  u32(3);
  u16(0xA405);
  u16(3);
  u32(1);
  u32(75);
  u32(0);
  u32(50);
  u32(1);
  u32(100);
  u32(1);
  const std::string jpeg = std::string("\xff\xd8\xff\xe1", 4) + char((tiff.size() + 8) >> 8) +
                           char((tiff.size() + 8) & 255) + std::string("Exif\0\0", 6) + tiff +
                           std::string("\xff\xd9", 2);
  const ExifInfo exif = ParseExif(jpeg);
  ASSERT_TRUE(exif.focal_mm.has_value());
  EXPECT_DOUBLE_EQ(*exif.focal_mm, 50.0);
  EXPECT_DOUBLE_EQ(*exif.focal_35mm, 75.0);
  const auto focal = FocalLengthInPixels(exif, 1000, 800, 0.0);
  ASSERT_TRUE(focal.has_value());
  EXPECT_DOUBLE_EQ(focal->focal_px, 500.0);  // 50 mm * 10 px/mm
  ExifInfo only_35mm;
  only_35mm.focal_35mm = 36.0;
  EXPECT_DOUBLE_EQ(FocalLengthInPixels(only_35mm, 1000, 800, 0)->focal_px, 1000.0);
  EXPECT_FALSE(FocalLengthInPixels(ExifInfo{}, 1000, 800, 0).has_value());
  // Garbage never crashes.
  EXPECT_FALSE(ParseExif(jpeg.substr(0, 20)).focal_mm.has_value());
  // A comment segment before APP1 (which libexif's own JPEG scan stops at).
  const std::string comment = std::string("\xff\xfe\x00\x07", 4) + "hello";
  const ExifInfo after_comment = ParseExif(jpeg.substr(0, 2) + comment + jpeg.substr(2));
  ASSERT_TRUE(after_comment.focal_mm.has_value());
  EXPECT_DOUBLE_EQ(*after_comment.focal_mm, 50.0);
}

// A 2x2 RGB TIFF whose IFD0 (orientation 6, make, model) and EXIF IFD lie
// after `pad` bytes, as libtiff writes them after the pixels.
std::string TiffWithExif(size_t pad) {
  std::string t("II*\0", 4);
  auto u16 = [&](uint16_t v) {
    t += char(v & 255);
    t += char(v >> 8);
  };
  auto u32 = [&](uint32_t v) {
    u16(v & 0xffff);
    u16(v >> 16);
  };
  auto entry = [&](uint16_t tag, uint16_t type, uint32_t count, uint32_t value) {
    u16(tag);
    u16(type);
    u32(count);
    u32(value);
  };
  const uint32_t ifd0 = uint32_t(8 + 12 + pad);
  u32(ifd0);
  t += std::string(12, '\x40') + std::string(pad, '\0');
  const uint32_t extra = ifd0 + 2 + 12 * 14 + 4;  // bits per sample, make, model
  const uint32_t exif = extra + 6 + 6 + 12;
  u16(14);
  entry(256, 3, 1, 2);
  entry(257, 3, 1, 2);
  entry(258, 3, 3, extra);
  entry(259, 3, 1, 1);
  entry(262, 3, 1, 2);
  entry(271, 2, 6, extra + 6);
  entry(272, 2, 12, extra + 12);
  entry(273, 4, 1, 8);
  entry(274, 3, 1, 6);
  entry(277, 3, 1, 3);
  entry(278, 3, 1, 2);
  entry(279, 4, 1, 12);
  entry(284, 3, 1, 1);
  entry(0x8769, 4, 1, exif);
  u32(0);
  u16(8);
  u16(8);
  u16(8);
  t += std::string("Canon\0", 6) + std::string("EOS 5D Mk  \0", 12);
  const uint32_t rationals = exif + 2 + 12 * 5 + 4;
  u16(5);
  entry(0x920A, 5, 1, rationals);  // FocalLength 83/2
  entry(0xA002, 4, 1, 4000);       // PixelXDimension
  entry(0xA20E, 5, 1, rationals + 8);
  entry(0xA210, 3, 1, 3);  // per cm
  entry(0xA405, 3, 1, 75);
  u32(0);
  for (uint32_t v : {83u, 2u, 100u, 1u}) u32(v);
  return t;
}

TEST(ImageInfoTest, TiffFileTagsAreReadWhereverItsDirectoriesLie) {
  // Beyond the first 64 KiB too, where libexif would stop.
  for (size_t pad : {size_t{0}, size_t{100000}}) {
    const std::string tiff = TiffWithExif(pad);
    const ImageHeader header = ParseImageHeader(tiff, "a.tif");
    EXPECT_EQ(header.format, "tiff");
    EXPECT_EQ(header.width, 2);
    EXPECT_EQ(header.height, 2);
    const ExifInfo exif = ParseExif(tiff);
    EXPECT_EQ(exif.orientation, 6) << pad;
    EXPECT_EQ(exif.make, "Canon");
    EXPECT_EQ(exif.model, "EOS 5D Mk");
    ASSERT_TRUE(exif.focal_mm.has_value()) << pad;
    EXPECT_DOUBLE_EQ(*exif.focal_mm, 41.5);
    EXPECT_DOUBLE_EQ(*exif.focal_35mm, 75.0);
    EXPECT_EQ(exif.pixel_x_dimension, 4000);
    EXPECT_DOUBLE_EQ(*exif.focal_plane_px_per_mm, 10.0);
    // Cut inside IFD0: an error naming the file, no tags.
    const std::string cut = tiff.substr(0, 8 + 12 + pad + 20);
    EXPECT_THROW(ParseImageHeader(cut, "cut.tif"), InputError);
    EXPECT_EQ(ParseExif(cut).orientation, 1);
  }
}

}  // namespace
}  // namespace headfit
