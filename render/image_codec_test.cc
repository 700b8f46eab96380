#include "render/image_codec.h"

#include <dlib/image_io.h>
#include <dlib/opencv/cv_image.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

cv::Mat RandomImage(int rows, int cols, int type, uint64_t seed) {
  cv::Mat image(rows, cols, type);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  return image;
}

// A smooth picture (JPEG keeps it within a few levels).
cv::Mat Gradient(int rows, int cols) {
  cv::Mat image(rows, cols, CV_8UC3);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uint8_t>(40 + x), static_cast<uint8_t>(200 - y),
                    static_cast<uint8_t>(100 + (x + y) / 4));
    }
  }
  return image;
}

double MaxAbsDifference(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

void WriteBytes(const fs::path& path, const std::string& bytes) { WriteFileAtomic(path, bytes); }

// --- PNGs built byte by byte, for the layouts headfit never writes. --------

void AppendBigEndian32(std::string* out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8)
    out->push_back(static_cast<char>((v >> shift) & 255));
}

void AppendChunk(std::string* png, const std::string& type, const std::string& data) {
  AppendBigEndian32(png, static_cast<uint32_t>(data.size()));
  const std::string body = type + data;
  *png += body;
  AppendBigEndian32(png, static_cast<uint32_t>(crc32(0, reinterpret_cast<const Bytef*>(body.data()),
                                                     static_cast<uInt>(body.size()))));
}

// `scanlines`: the raw rows without the filter byte (filter 0 is added).
std::string MakePng(int width, int height, int bit_depth, int color_type,
                    const std::vector<std::string>& scanlines,
                    const std::vector<std::pair<std::string, std::string>>& before_idat = {}) {
  std::string png("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  AppendBigEndian32(&ihdr, width);
  AppendBigEndian32(&ihdr, height);
  ihdr += static_cast<char>(bit_depth);
  ihdr += static_cast<char>(color_type);
  ihdr += std::string(3, '\0');  // deflate, adaptive filtering, no interlace
  AppendChunk(&png, "IHDR", ihdr);
  for (const auto& [type, data] : before_idat) AppendChunk(&png, type, data);
  std::string raw;
  for (const std::string& row : scanlines) raw += '\0' + row;
  uLongf size = compressBound(raw.size());
  std::string compressed(size, '\0');
  EXPECT_EQ(compress(reinterpret_cast<Bytef*>(compressed.data()), &size,
                     reinterpret_cast<const Bytef*>(raw.data()), raw.size()),
            Z_OK);
  compressed.resize(size);
  AppendChunk(&png, "IDAT", compressed);
  AppendChunk(&png, "IEND", "");
  return png;
}

std::string Samples16(const std::vector<uint16_t>& values) {
  std::string out;
  for (uint16_t v : values) {
    out += static_cast<char>(v >> 8);
    out += static_cast<char>(v & 255);
  }
  return out;
}

TEST(ImageCodecTest, PngRoundTripIsBitExactAndDeterministic) {
  const fs::path dir = testing::MakeTempDir("codec-png");
  const cv::Mat bgr = RandomImage(37, 53, CV_8UC3, 1);
  const cv::Mat gray = RandomImage(29, 41, CV_8UC1, 2);
  for (PngCompression compression : {PngCompression::kFast, PngCompression::kSmall}) {
    const std::string bytes = EncodePng(bgr, compression);
    EXPECT_EQ(bytes, EncodePng(bgr.clone(), compression)) << "same pixels, same bytes";
    const cv::Mat decoded = DecodeImage(bytes, "c.png", PixelFormat::kBgr).pixels;
    ASSERT_EQ(decoded.type(), CV_8UC3);
    EXPECT_EQ(MaxAbsDifference(decoded, bgr), 0);

    const std::string gray_bytes = EncodePng(gray, compression);
    const cv::Mat gray_decoded = DecodeImage(gray_bytes, "g.png", PixelFormat::kGray).pixels;
    ASSERT_EQ(gray_decoded.type(), CV_8UC1);
    EXPECT_EQ(MaxAbsDifference(gray_decoded, gray), 0);
    // Grey read as colour: three equal channels.
    const cv::Mat as_colour = DecodeImage(gray_bytes, "g.png", PixelFormat::kBgr).pixels;
    ASSERT_EQ(as_colour.type(), CV_8UC3);
    std::vector<cv::Mat> channels;
    cv::split(as_colour, channels);
    for (const cv::Mat& channel : channels) EXPECT_EQ(MaxAbsDifference(channel, gray), 0);
  }
  // Through files, and a region of interest (rows not contiguous).
  const cv::Mat roi = bgr(cv::Rect(5, 3, 20, 10));
  WriteImageAtomic(dir / "roi.png", roi);
  EXPECT_EQ(MaxAbsDifference(ReadBgrImage(dir / "roi.png"), roi), 0);
  WriteImageAtomic(dir / "gray.png", gray);
  EXPECT_EQ(MaxAbsDifference(ReadGrayImage(dir / "gray.png"), gray), 0);
  // BGRA: the colour comes back, the alpha is dropped.
  const cv::Mat bgra = RandomImage(8, 9, CV_8UC4, 3);
  const cv::Mat bgr_of_bgra =
      DecodeImage(EncodePng(bgra, PngCompression::kFast), "a.png", PixelFormat::kBgr).pixels;
  cv::Mat expected;
  cv::extractChannel(bgra, expected, 0);
  cv::Mat blue;
  cv::extractChannel(bgr_of_bgra, blue, 0);
  EXPECT_EQ(MaxAbsDifference(blue, expected), 0);
  for (const auto& entry : fs::directory_iterator(dir)) {
    EXPECT_FALSE(IsTemporaryPath(entry.path())) << entry.path();
  }
}

TEST(ImageCodecTest, SamplePhotoReencodesToItsOwnBytes) {
  // The committed photos were written with level 9 by cv::imwrite; the
  // codec's encoder must give the same bytes (render_slow_test regenerates
  // them and compares hashes).
  const fs::path photo = fs::path(HEADFIT_SOURCE_DIR) / "sample_data/photos/view_003.png";
  const cv::Mat pixels = ReadBgrImage(photo);
  EXPECT_EQ(pixels.cols, 1024);
  EXPECT_EQ(pixels.rows, 768);
  EXPECT_TRUE(EncodePng(pixels, PngCompression::kSmall) == ReadFileToString(photo));
}

TEST(ImageCodecTest, SixteenBitPngKeepsTheHighByte) {
  // 0x00FF would saturate to 255 and keep 255 as its low byte; 0x0100 would
  // saturate to 255 and give 0 as its low byte. Scaled, they are 0 and 1.
  const std::vector<uint16_t> values = {0x00FF, 0x0100, 0x8000, 0xFFFF, 0x7F80, 0x1234};
  const std::string rgb16 = MakePng(2, 1, 16, 2, {Samples16(values)});
  const cv::Mat bgr = DecodeImage(rgb16, "rgb16.png", PixelFormat::kBgr).pixels;
  ASSERT_EQ(bgr.type(), CV_8UC3);
  ASSERT_EQ(bgr.cols, 2);
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(0x80, 0x01, 0x00));  // B, G, R
  EXPECT_EQ(bgr.at<cv::Vec3b>(0, 1), cv::Vec3b(0x12, 0x7F, 0xFF));

  const std::string gray16 = MakePng(3, 1, 16, 0, {Samples16({0x00FF, 0x0100, 0xFFFF})});
  const cv::Mat gray = DecodeImage(gray16, "gray16.png", PixelFormat::kGray).pixels;
  ASSERT_EQ(gray.type(), CV_8UC1);
  EXPECT_EQ(gray.at<uint8_t>(0, 0), 0);
  EXPECT_EQ(gray.at<uint8_t>(0, 1), 1);
  EXPECT_EQ(gray.at<uint8_t>(0, 2), 255);
  const cv::Mat gray_as_bgr = DecodeImage(gray16, "gray16.png", PixelFormat::kBgr).pixels;
  EXPECT_EQ(gray_as_bgr.at<cv::Vec3b>(0, 1), cv::Vec3b(1, 1, 1));

  // 16-bit RGBA: alpha dropped, colour scaled.
  const std::string rgba16 = MakePng(1, 1, 16, 6, {Samples16({0x0100, 0x8000, 0xFFFF, 0x0000})});
  EXPECT_EQ(DecodeImage(rgba16, "rgba16.png", PixelFormat::kBgr).pixels.at<cv::Vec3b>(0, 0),
            cv::Vec3b(0xFF, 0x80, 0x01));
}

TEST(ImageCodecTest, PaletteGrayAlphaAndLowBitPngsExpand) {
  // Palette with transparency: the colour of the entry, alpha dropped.
  const std::string palette = MakePng(
      2, 1, 8, 3, {std::string("\x00\x01", 2)},
      {{"PLTE", std::string("\x10\x20\x30\xA0\xB0\xC0", 6)}, {"tRNS", std::string("\x00\xFF", 2)}});
  const cv::Mat p = DecodeImage(palette, "palette.png", PixelFormat::kBgr).pixels;
  EXPECT_EQ(p.at<cv::Vec3b>(0, 0), cv::Vec3b(0x30, 0x20, 0x10));
  EXPECT_EQ(p.at<cv::Vec3b>(0, 1), cv::Vec3b(0xC0, 0xB0, 0xA0));
  // Grey + alpha.
  const std::string gray_alpha = MakePng(1, 1, 8, 4, {std::string("\x64\x00", 2)});
  EXPECT_EQ(DecodeImage(gray_alpha, "ga.png", PixelFormat::kBgr).pixels.at<cv::Vec3b>(0, 0),
            cv::Vec3b(100, 100, 100));
  // 1-bit grey: 0 and 1 become 0 and 255.
  const std::string bits = MakePng(8, 1, 1, 0, {std::string("\xA0", 1)});  // 1010 0000
  const cv::Mat b = DecodeImage(bits, "bits.png", PixelFormat::kGray).pixels;
  ASSERT_EQ(b.cols, 8);
  EXPECT_EQ(b.at<uint8_t>(0, 0), 255);
  EXPECT_EQ(b.at<uint8_t>(0, 1), 0);
  EXPECT_EQ(b.at<uint8_t>(0, 2), 255);
  EXPECT_EQ(b.at<uint8_t>(0, 7), 0);
}

TEST(ImageCodecTest, DecodesAJpegThatDlibEncoded) {
  const fs::path dir = testing::MakeTempDir("codec-jpeg");
  const cv::Mat bgr = Gradient(48, 64);
  dlib::save_jpeg(dlib::cv_image<dlib::bgr_pixel>(bgr), (dir / "colour.jpg").string(), 95);
  const cv::Mat decoded = ReadBgrImage(dir / "colour.jpg");
  ASSERT_EQ(decoded.type(), CV_8UC3);
  ASSERT_EQ(decoded.size(), bgr.size());
  EXPECT_LE(MaxAbsDifference(decoded, bgr), 12);
  EXPECT_LT(cv::norm(decoded, bgr, cv::NORM_L1) / bgr.total() / 3, 2.0);
  // libjpeg's own grey conversion, close to the colour decode's luma.
  const cv::Mat gray = ReadGrayImage(dir / "colour.jpg");
  ASSERT_EQ(gray.type(), CV_8UC1);
  EXPECT_NEAR(
      cv::mean(gray)[0],
      cv::mean(decoded)[0] * 0.114 + cv::mean(decoded)[1] * 0.587 + cv::mean(decoded)[2] * 0.299,
      1.0);

  // A grey JPEG read as colour: three equal channels.
  cv::Mat grey_source(30, 40, CV_8UC1);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) grey_source.at<uint8_t>(y, x) = static_cast<uint8_t>(50 + 3 * x);
  }
  dlib::save_jpeg(dlib::cv_image<unsigned char>(grey_source), (dir / "grey.jpg").string(), 95);
  const cv::Mat grey_as_bgr = ReadBgrImage(dir / "grey.jpg");
  ASSERT_EQ(grey_as_bgr.type(), CV_8UC3);
  std::vector<cv::Mat> channels;
  cv::split(grey_as_bgr, channels);
  EXPECT_EQ(MaxAbsDifference(channels[0], channels[2]), 0);
  EXPECT_LE(MaxAbsDifference(channels[1], grey_source), 6);
}

TEST(ImageCodecTest, ExifOrientationIsNotApplied) {
  // A 64x48 JPEG that says "rotate 90 degrees" (orientation 6): decoding
  // keeps the pixels as stored; the ingest turns them upright.
  const fs::path dir = testing::MakeTempDir("codec-exif");
  dlib::save_jpeg(dlib::cv_image<dlib::bgr_pixel>(Gradient(48, 64)), (dir / "a.jpg").string(), 90);
  const std::string plain = ReadFileToString(dir / "a.jpg");
  const std::string rotated = testing::WithExifOrientation(plain, 6);
  const DecodedImage decoded = DecodeImage(rotated, "rotated.jpg", PixelFormat::kBgr);
  EXPECT_EQ(decoded.pixels.cols, 64);
  EXPECT_EQ(decoded.pixels.rows, 48);
  EXPECT_EQ(MaxAbsDifference(decoded.pixels, DecodeImage(plain, "a.jpg", PixelFormat::kBgr).pixels),
            0);
  EXPECT_TRUE(decoded.warnings.empty());
}

TEST(ImageCodecTest, UprightFromStoredUndoesEveryOrientation) {
  // A 3x2 image with distinct pixels; each orientation's stored form,
  // written out by hand from TIFF 6.0's definition (where the stored row 0
  // and column 0 lie), must come back upright.
  cv::Mat upright(2, 3, CV_8UC1);
  for (int i = 0; i < 6; ++i) upright.at<uint8_t>(i / 3, i % 3) = static_cast<uint8_t>(i + 1);
  // Upright:  1 2 3 / 4 5 6.
  const std::map<int, std::vector<std::vector<int>>> stored_by_orientation = {
      {1, {{1, 2, 3}, {4, 5, 6}}},
      {2, {{3, 2, 1}, {6, 5, 4}}},          // row 0 top, column 0 right
      {3, {{6, 5, 4}, {3, 2, 1}}},          // bottom, right
      {4, {{4, 5, 6}, {1, 2, 3}}},          // bottom, left
      {5, {{1, 4}, {2, 5}, {3, 6}}},        // left, top
      {6, {{3, 6}, {2, 5}, {1, 4}}},        // right, top: turned 90 degrees counterclockwise
      {7, {{6, 3}, {5, 2}, {4, 1}}},        // right, bottom
      {8, {{4, 1}, {5, 2}, {6, 3}}}};       // left, bottom
  for (const auto& [orientation, rows] : stored_by_orientation) {
    cv::Mat stored(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()), CV_8UC1);
    for (int r = 0; r < stored.rows; ++r) {
      for (int c = 0; c < stored.cols; ++c) stored.at<uint8_t>(r, c) = rows[r][c];
    }
    EXPECT_EQ(MaxAbsDifference(UprightFromStored(stored, orientation), upright), 0) << orientation;
    EXPECT_EQ(MaxAbsDifference(StoredFromUpright(upright, orientation), stored), 0) << orientation;
  }
  EXPECT_THROW(UprightFromStored(upright, 9), InputError);
  EXPECT_THROW(UprightFromStored(upright, 0), InputError);
}

TEST(ImageCodecTest, DamagedFilesAreInputErrorsNamingTheFile) {
  const fs::path dir = testing::MakeTempDir("codec-damaged");
  WriteImageAtomic(dir / "good.png", RandomImage(64, 64, CV_8UC3, 4));
  // Noise: the entropy-coded data is most of the file, so the cuts below hit it.
  dlib::save_jpeg(dlib::cv_image<dlib::bgr_pixel>(RandomImage(64, 96, CV_8UC3, 5)),
                  (dir / "good.jpg").string(), 95);
  const std::string png = ReadFileToString(dir / "good.png");
  const std::string jpeg = ReadFileToString(dir / "good.jpg");
  std::string flipped_png = png;
  for (size_t k = png.size() / 2; k < png.size() / 2 + 32; ++k) flipped_png[k] ^= 0x5a;
  std::string flipped_jpeg = jpeg;
  for (size_t k = jpeg.size() / 2; k < jpeg.size() / 2 + 32; ++k) flipped_jpeg[k] ^= 0x5a;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"truncated.png", png.substr(0, png.size() / 2)},
      {"flipped.png", flipped_png},
      {"truncated.jpg", jpeg.substr(0, jpeg.size() / 2)},
      {"damaged.jpg", flipped_jpeg},
      {"header-only.jpg", jpeg.substr(0, 2)},
      {"text.png", "not an image\n"},
      {"empty.png", ""},
      {"truncated.ppm", "P6\n4 4\n255\n" + std::string(10, 'x')},
      {"bad.tif", std::string("II*\0\xff\xff\xff\x7f", 8)},
  };
  for (const auto& [name, bytes] : cases) {
    const fs::path path = dir / name;
    WriteBytes(path, bytes);
    for (PixelFormat format : {PixelFormat::kBgr, PixelFormat::kGray}) {
      try {
        const cv::Mat image =
            format == PixelFormat::kBgr ? ReadBgrImage(path) : ReadGrayImage(path);
        ADD_FAILURE() << name << " was decoded: " << image.size();
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
      }
    }
  }
  try {
    ReadBgrImage(dir / "flipped.png");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("libpng error"), std::string::npos) << e.what();
  }
  try {
    ReadBgrImage(dir / "truncated.jpg");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Premature end of JPEG file"), std::string::npos)
        << e.what();
  }
  // In memory, damage is reported with the pixels (the ingest decides).
  const DecodedImage damaged = DecodeImage(flipped_jpeg, "damaged.jpg", PixelFormat::kBgr);
  EXPECT_NE(damaged.damage.find("Corrupt JPEG data"), std::string::npos) << damaged.damage;
  EXPECT_FALSE(damaged.warnings.empty());
  EXPECT_EQ(damaged.pixels.size(), cv::Size(96, 64));

  try {
    ReadBgrImage(dir / "missing.png");
    ADD_FAILURE() << "a missing file was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find((dir / "missing.png").string()), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos) << e.what();
  }
}

TEST(ImageCodecTest, NetpbmAndTiff) {
  // P6 (8-bit), P5 (16-bit, big-endian, scaled), P3 (ASCII, maxval 15).
  const cv::Mat p6 =
      DecodeImage("P6\n# comment\n2 1\n255\n\x01\x02\x03\xfa\xfb\xfc", "a.ppm", PixelFormat::kBgr)
          .pixels;
  EXPECT_EQ(p6.at<cv::Vec3b>(0, 0), cv::Vec3b(3, 2, 1));
  EXPECT_EQ(p6.at<cv::Vec3b>(0, 1), cv::Vec3b(0xfc, 0xfb, 0xfa));
  const cv::Mat p5 =
      DecodeImage(std::string("P5 2 1 65535\n\xff\xff\x80\x00", 17), "a.pgm", PixelFormat::kGray)
          .pixels;
  ASSERT_EQ(p5.type(), CV_8UC1);
  EXPECT_EQ(p5.at<uint8_t>(0, 0), 255);
  EXPECT_EQ(p5.at<uint8_t>(0, 1), 128);
  const cv::Mat p3 = DecodeImage("P3 1 1 15 15 0 5", "a.ppm", PixelFormat::kBgr).pixels;
  EXPECT_EQ(p3.at<cv::Vec3b>(0, 0), cv::Vec3b(85, 0, 255));

  // An uncompressed 2x2 RGB TIFF, stored rows top first; Orientation 3
  // (rotated 180 degrees) is recorded but not applied.
  const auto tiff = [](uint16_t orientation) {
    std::string t("II*\0\x08\0\0\0", 8);
    const auto u16 = [&t](uint16_t v) {
      t += static_cast<char>(v & 255);
      t += static_cast<char>(v >> 8);
    };
    const auto u32 = [&](uint32_t v) {
      u16(static_cast<uint16_t>(v & 0xffff));
      u16(static_cast<uint16_t>(v >> 16));
    };
    const auto entry = [&](uint16_t tag, uint16_t type, uint32_t value) {
      u16(tag);
      u16(type);
      u32(tag == 258 ? 3 : 1);
      u32(value);
    };
    u16(11);
    entry(256, 3, 2);            // width
    entry(257, 3, 2);            // height
    entry(258, 3, 146);          // bits per sample: 3 shorts at 146
    entry(259, 3, 1);            // no compression
    entry(262, 3, 2);            // RGB
    entry(273, 4, 152);          // strip offset
    entry(274, 3, orientation);  // orientation
    entry(277, 3, 3);            // samples per pixel
    entry(278, 3, 2);            // rows per strip
    entry(279, 4, 12);           // strip bytes
    entry(284, 3, 1);            // chunky
    u32(0);
    u16(8);
    u16(8);
    u16(8);
    t += std::string("\x0a\x0b\x0c\x14\x15\x16\x1e\x1f\x20\x28\x29\x2a", 12);
    return t;
  };
  for (uint16_t orientation : {1, 3}) {
    const cv::Mat t = DecodeImage(tiff(orientation), "a.tif", PixelFormat::kBgr).pixels;
    ASSERT_EQ(t.size(), cv::Size(2, 2)) << orientation;
    EXPECT_EQ(t.at<cv::Vec3b>(0, 0), cv::Vec3b(0x0c, 0x0b, 0x0a)) << orientation;
    EXPECT_EQ(t.at<cv::Vec3b>(0, 1), cv::Vec3b(0x16, 0x15, 0x14)) << orientation;
    EXPECT_EQ(t.at<cv::Vec3b>(1, 0), cv::Vec3b(0x20, 0x1f, 0x1e)) << orientation;
  }
}

TEST(ImageCodecTest, WriteErrorsNameTheFile) {
  const fs::path dir = testing::MakeTempDir("codec-write");
  WriteFileAtomic(dir / "a_file", "x");
  const cv::Mat image = RandomImage(4, 4, CV_8UC3, 5);
  const std::vector<fs::path> bad = {dir / "a_file" / "below_a_file.png",
                                     dir / "a_file" / "below_a_file.jpg", dir / "x.tif"};
  for (const fs::path& path : bad) {
    try {
      WriteImageAtomic(path, image);
      ADD_FAILURE() << path << " was written";
    } catch (const StageError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(path.string() + ": cannot write the image", 0), 0u)
          << e.what();
    }
  }
  EXPECT_THROW(EncodePng(cv::Mat(2, 2, CV_32FC1), PngCompression::kFast), StageError);
  EXPECT_THROW(EncodeJpeg(cv::Mat(2, 2, CV_32FC1)), StageError);
  EXPECT_THROW(EncodeJpeg(RandomImage(4, 4, CV_8UC4, 6)), StageError) << "no alpha in JPEG";
  EXPECT_THROW(EncodeJpeg(image, 0), StageError);
  EXPECT_THROW(EncodeJpeg(image, 101), StageError);
  try {
    WriteImageAtomic(dir / "bgra.jpg", RandomImage(4, 4, CV_8UC4, 6));
    ADD_FAILURE() << "a BGRA JPEG was written";
  } catch (const StageError& e) {
    EXPECT_NE(std::string(e.what()).find("bgra.jpg: cannot write the image"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "bgra.jpg"));
}

// A smooth colour image with a drawn line, like an overlay on a photo.
cv::Mat OverlayLikeImage() {
  cv::Mat image(96, 128, CV_8UC3);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      image.at<cv::Vec3b>(y, x) =
          cv::Vec3b(static_cast<uint8_t>(40 + x), static_cast<uint8_t>(60 + y),
                    static_cast<uint8_t>(200 - x / 2));
    }
  }
  // A 3 px wide line from (10, 10) to (110, 80): a sharp edge across the gradient.
  const double dx = 100, dy = 70, length = std::hypot(dx, dy);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const double t = ((x - 10) * dx + (y - 10) * dy) / (length * length);
      const double across = std::abs((x - 10) * dy - (y - 10) * dx) / length;
      if (t >= 0 && t <= 1 && across <= 1.5) image.at<cv::Vec3b>(y, x) = cv::Vec3b(255, 220, 0);
    }
  }
  return image;
}

TEST(ImageCodecTest, JpegRoundTripIsCloseDeterministicAndSmall) {
  const fs::path dir = testing::MakeTempDir("codec-jpeg");
  const cv::Mat bgr = OverlayLikeImage();
  const std::string bytes = EncodeJpeg(bgr);
  EXPECT_EQ(bytes, EncodeJpeg(bgr.clone())) << "same pixels, same bytes";
  EXPECT_EQ(bytes.substr(0, 3), std::string("\xFF\xD8\xFF")) << "a JPEG stream";
  const cv::Mat decoded = DecodeImage(bytes, "c.jpg", PixelFormat::kBgr).pixels;
  ASSERT_EQ(decoded.type(), CV_8UC3);
  ASSERT_EQ(decoded.size(), bgr.size());
  // Lossy, but close where the eye looks: the mean error is below one grey
  // level per channel on the smooth part and a few levels at the line.
  cv::Mat difference;
  cv::absdiff(decoded, bgr, difference);
  EXPECT_LT(cv::mean(difference)[0] + cv::mean(difference)[1] + cv::mean(difference)[2], 6.0)
      << cv::mean(difference);
  EXPECT_LT(MaxAbsDifference(decoded, bgr), 80) << MaxAbsDifference(decoded, bgr);
  // A lower quality gives fewer bytes than the overlay default.
  EXPECT_LT(EncodeJpeg(bgr, 50).size(), bytes.size());
  EXPECT_LT(bytes.size(), EncodePng(bgr, PngCompression::kFast).size());

  // Grey, through a file; a region of interest (rows not contiguous).
  cv::Mat gray;
  cv::extractChannel(bgr, gray, 1);
  WriteImageAtomic(dir / "gray.jpeg", gray);
  const cv::Mat gray_back = ReadGrayImage(dir / "gray.jpeg");
  ASSERT_EQ(gray_back.size(), gray.size());
  cv::absdiff(gray_back, gray, difference);
  EXPECT_LT(cv::mean(difference)[0], 2.0);
  const cv::Mat roi = bgr(cv::Rect(5, 3, 40, 30));
  WriteImageAtomic(dir / "roi.JPG", roi);
  const cv::Mat roi_back = ReadBgrImage(dir / "roi.JPG");
  ASSERT_EQ(roi_back.size(), roi.size());
  cv::absdiff(roi_back, roi, difference);
  // The line is a larger part of the crop: up to 3 levels per channel.
  EXPECT_LT(cv::mean(difference)[0] + cv::mean(difference)[1] + cv::mean(difference)[2], 9.0)
      << cv::mean(difference);
}

}  // namespace
}  // namespace headfit
