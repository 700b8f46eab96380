// The report opens offline in a real browser (headless Chromium from Debian)
// and shows its images: a workspace with photos is reported, the page is
// screenshotted, and the photos' pixels must appear in the screenshot.
#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/core.hpp>

#include "core/file_util.h"
#include "core/testing.h"
#include "render/image_codec.h"
#include "tests/test_util.h"

namespace headfit {
namespace {

using testing::RunHeadfit;

constexpr const char* kChromium = "/usr/bin/chromium";

TEST(ReportTest, RendersInHeadlessChromiumWithItsImages) {
  if (!fs::exists(kChromium)) {
    if (testing::RunningUnderCi()) FAIL() << "CI=true but " << kChromium << " is missing";
    GTEST_SKIP() << kChromium << " not installed (apt-get install chromium)";
  }
  const fs::path root = testing::MakeTempDir("report");
  const fs::path photos = root / "photos";
  const fs::path work = root / "work";
  fs::create_directories(photos);
  // Saturated noise: unlike anything else on the page (white, grey text).
  for (int i = 0; i < 2; ++i) {
    cv::Mat image(300, 400, CV_8UC3);
    cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
    WriteImageAtomic(photos / ("p" + std::to_string(i) + ".png"), image);
  }
  ASSERT_EQ(RunHeadfit("run '" + photos.string() + "' -o '" + work.string() + "' --to ingest -q")
                .exit_code,
            0);
  const auto report = RunHeadfit("report '" + work.string() + "'");
  ASSERT_EQ(report.exit_code, 0) << report.output;
  const fs::path index = work / "report" / "index.html";
  ASSERT_TRUE(fs::exists(index));
  const std::string html = ReadFileToString(index);
  EXPECT_EQ(html.find("http://"), std::string::npos) << "the report must not use the network";
  EXPECT_EQ(html.find("https://"), std::string::npos);

  const fs::path screenshot = root / "screenshot.png";
  const std::string command =
      std::string(kChromium) +
      " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run"
      " --disable-background-networking --disable-component-update --disable-sync"
      " --user-data-dir='" +
      (root / "profile").string() +
      "' --window-size=1400,1800"
      " --screenshot='" +
      screenshot.string() + "' 'file://" + index.string() + "' > '" +
      (root / "chromium.log").string() + "' 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << ReadFileToString(root / "chromium.log");
  ASSERT_TRUE(fs::exists(screenshot)) << ReadFileToString(root / "chromium.log");
  const cv::Mat shot = ReadBgrImage(screenshot);
  // Pixels far from grey (|R-G| + |G-B| large) come only from the photos.
  int colourful = 0;
  for (int y = 0; y < shot.rows; ++y) {
    for (int x = 0; x < shot.cols; ++x) {
      const cv::Vec3b p = shot.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - p[1]) + std::abs(p[1] - p[2]) > 120) ++colourful;
    }
  }
  const double fraction = double(colourful) / (shot.rows * shot.cols);
  EXPECT_GT(fraction, 0.02) << "the photos do not show in the rendered report";
}

}  // namespace
}  // namespace headfit
