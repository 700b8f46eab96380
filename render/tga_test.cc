#include "render/tga.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/file_util.h"
#include "core/testing.h"

namespace headfit {
namespace {

// An 18-byte TGA header.
std::string Header(int type, int width, int height, int bits, int descriptor, int id_length = 0,
                   int colormap_type = 0, int colormap_length = 0, int colormap_bits = 0) {
  std::string h(18, '\0');
  h[0] = static_cast<char>(id_length);
  h[1] = static_cast<char>(colormap_type);
  h[2] = static_cast<char>(type);
  h[5] = static_cast<char>(colormap_length & 0xff);
  h[6] = static_cast<char>(colormap_length >> 8);
  h[7] = static_cast<char>(colormap_bits);
  h[12] = static_cast<char>(width & 0xff);
  h[13] = static_cast<char>(width >> 8);
  h[14] = static_cast<char>(height & 0xff);
  h[15] = static_cast<char>(height >> 8);
  h[16] = static_cast<char>(bits);
  h[17] = static_cast<char>(descriptor);
  return h;
}

std::string Bytes(const std::vector<int>& values) {
  std::string s;
  for (int v : values) s.push_back(static_cast<char>(v));
  return s;
}

// A 3 x 2 picture, as it looks (top row first), RGB.
const int kPicture[2][3][3] = {{{10, 20, 30}, {40, 50, 60}, {70, 80, 90}},
                               {{15, 25, 35}, {45, 55, 65}, {75, 85, 95}}};

void ExpectPicture(const TgaImage& image) {
  ASSERT_EQ(image.width, 3);
  ASSERT_EQ(image.height, 2);
  ASSERT_GE(image.channels, 3);
  for (int y = 0; y < 2; ++y) {
    for (int x = 0; x < 3; ++x) {
      for (int c = 0; c < 3; ++c)
        EXPECT_EQ(image.At(x, y, c), kPicture[y][x][c]) << "x=" << x << " y=" << y << " c=" << c;
    }
  }
}

// The file's BGR bytes of one picture row.
std::string BgrRow(int y, bool with_alpha, int alpha = 255) {
  std::string s;
  for (int x = 0; x < 3; ++x) {
    s += Bytes({kPicture[y][x][2], kPicture[y][x][1], kPicture[y][x][0]});
    if (with_alpha) s += Bytes({alpha + x});
  }
  return s;
}

TEST(TgaTest, ReadsUncompressedBottomUpTrueColour) {
  // Default origin: the first stored row is the BOTTOM of the picture.
  const std::string file = Header(2, 3, 2, 24, 0x00) + BgrRow(1, false) + BgrRow(0, false);
  const TgaImage image = ParseTga(file, "mem.tga");
  EXPECT_EQ(image.channels, 3);
  ExpectPicture(image);
}

TEST(TgaTest, ReadsUncompressedTopDownWithAlphaAndSkipsIdAndColourMap) {
  // Top-left origin, 8 alpha bits, a 3-byte image ID and a 2-entry 24-bit
  // colour map that a true-colour file may carry; trailing footer ignored.
  const std::string file = Header(2, 3, 2, 32, 0x28, 3, 1, 2, 24) + "abc" + std::string(6, '\x7f') +
                           BgrRow(0, true, 100) + BgrRow(1, true, 200) + "TRUEVISION-XFILE.";
  const TgaImage image = ParseTga(file, "mem.tga");
  EXPECT_EQ(image.channels, 4);
  ExpectPicture(image);
  EXPECT_EQ(image.At(0, 0, 3), 100);
  EXPECT_EQ(image.At(2, 0, 3), 102);
  EXPECT_EQ(image.At(1, 1, 3), 201);
}

TEST(TgaTest, ReadsRightToLeftRows) {
  std::string file = Header(2, 3, 2, 24, 0x30);  // top-right origin
  for (int y = 0; y < 2; ++y) {
    for (int x = 2; x >= 0; --x)
      file += Bytes({kPicture[y][x][2], kPicture[y][x][1], kPicture[y][x][0]});
  }
  ExpectPicture(ParseTga(file, "mem.tga"));
}

TEST(TgaTest, RunLengthTrueColourMatchesUncompressed) {
  // 4 x 3, bottom-up: a run that crosses from the first stored row into the
  // second, a raw packet, and a final run.
  const std::string red = Bytes({0, 0, 255}), blue = Bytes({255, 0, 0});
  const std::string rle = Header(10, 4, 3, 24, 0x00) + Bytes({0x80 | 5}) + red +  // 6 x red
                          Bytes({2}) + blue + Bytes({1, 2, 3}) + blue +           // raw 3
                          Bytes({0x80 | 2}) + Bytes({9, 8, 7});                   // 3 x (7,8,9)
  std::string raw = Header(2, 4, 3, 24, 0x00);
  for (int i = 0; i < 6; ++i) raw += red;
  raw += blue + Bytes({1, 2, 3}) + blue;
  for (int i = 0; i < 3; ++i) raw += Bytes({9, 8, 7});
  const TgaImage a = ParseTga(rle, "rle.tga");
  const TgaImage b = ParseTga(raw, "raw.tga");
  EXPECT_EQ(a.pixels, b.pixels);
  // Stored first = bottom row: the bottom-left pixel is red, the top-right
  // one (7, 8, 9), and the first pixel of the middle row is red (the run
  // crossed the row boundary).
  EXPECT_EQ(a.At(0, 2, 0), 255);
  EXPECT_EQ(a.At(0, 2, 2), 0);
  EXPECT_EQ(a.At(1, 1, 0), 255);
  EXPECT_EQ(a.At(2, 1, 0), 0);
  EXPECT_EQ(a.At(2, 1, 2), 255);
  EXPECT_EQ(a.At(3, 0, 0), 7);
  EXPECT_EQ(a.At(3, 0, 2), 9);
}

TEST(TgaTest, ReadsGreyRawAndRunLength) {
  const std::string raw = Header(3, 2, 2, 8, 0x20) + Bytes({1, 2, 3, 4});  // top-down
  const TgaImage a = ParseTga(raw, "grey.tga");
  EXPECT_EQ(a.channels, 1);
  EXPECT_EQ(a.pixels, (std::vector<uint8_t>{1, 2, 3, 4}));
  const std::string rle = Header(11, 2, 2, 8, 0x00) + Bytes({0x80 | 2, 200}) + Bytes({0, 50});
  const TgaImage b = ParseTga(rle, "grey.tga");
  // Bottom-up: stored 200 200 | 200 50 -> top row 200 50.
  EXPECT_EQ(b.pixels, (std::vector<uint8_t>{200, 50, 200, 200}));
}

void ExpectError(const std::string& bytes, const std::string& needle) {
  try {
    ParseTga(bytes, "bad.tga");
    ADD_FAILURE() << "no error; expected " << needle;
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.tga"), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

TEST(TgaTest, RefusesBadHeadersAndTruncatedData) {
  ExpectError("", "header");
  ExpectError(Header(2, 3, 2, 24, 0).substr(0, 17), "header");
  ExpectError(Header(1, 3, 2, 8, 0), "image type 1");
  ExpectError(Header(9, 3, 2, 8, 0), "image type 9");
  ExpectError(Header(2, 3, 2, 16, 0), "16 bits");
  ExpectError(Header(3, 3, 2, 24, 0), "24 bits");
  ExpectError(Header(2, 3, 2, 24, 0x40), "interleaved");
  ExpectError(Header(2, 0, 2, 24, 0), "image size");
  ExpectError(Header(2, 3, 2, 24, 0, 0, 2), "colour map type");
  // An ID or colour map longer than the file.
  ExpectError(Header(2, 3, 2, 24, 0, 200), "image ID or colour map");
  ExpectError(Header(2, 3, 2, 24, 0, 0, 1, 60000, 32), "image ID or colour map");
  // Raw pixels cut short by one byte.
  ExpectError(Header(2, 3, 2, 24, 0) + BgrRow(1, false) + BgrRow(0, false).substr(0, 8),
              "file ends inside the pixel data");
  // A header claiming 16384 x 16384 RLE pixels in a tiny file: refused
  // before any allocation.
  ExpectError(Header(10, 16384, 16384, 32, 0) + Bytes({0x80 | 127, 1, 2, 3, 4}),
              "file ends inside the pixel data");
  ExpectError(Header(2, 20000, 2, 24, 0), "image size");
  // Run-length data that stops early, a packet cut inside its values, and a
  // packet running past the last pixel.
  const std::string rle = Header(10, 4, 4, 24, 0);
  ExpectError(
      rle + Bytes({0x80 | 3, 1, 2, 3}) + Bytes({0x80 | 3, 1, 2, 3}) + Bytes({0x80 | 3, 1, 2, 3}),
      "file ends inside the run-length data");
  ExpectError(
      rle + Bytes({0x80 | 3, 1, 2, 3}) + Bytes({7, 1, 2, 3, 4, 5, 6}) + std::string(12, '\0'),
      "file ends inside a run-length packet");
  ExpectError(rle + Bytes({0x80 | 9, 1, 2, 3}) + Bytes({0x80 | 7, 1, 2, 3}) + std::string(16, '\0'),
              "overruns the image");
}

TEST(TgaTest, ReadTgaNamesAMissingFile) {
  try {
    ReadTga("/nonexistent/head.tga");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/head.tga"), std::string::npos);
  }
}

TEST(TgaTest, ReadsLadHeadTextures) {
  HEADFIT_REQUIRE_SHARED("lad/head_color.tga");
  HEADFIT_REQUIRE_SHARED("lad/head_skingrain.tga");
  const TgaImage color = ReadTga(testing::SharedDataDir() / "lad" / "head_color.tga");
  ASSERT_EQ(color.width, 512);
  ASSERT_EQ(color.height, 512);
  ASSERT_EQ(color.channels, 4);
  // Mostly white (the layer is transparent there) with a painted mouth
  // cavity at the bottom centre that is opaque: the file is bottom-up, so a
  // wrong flip would put it at the top.
  int opaque_top = 0, opaque_bottom = 0, white = 0;
  for (int y = 0; y < 512; ++y) {
    for (int x = 0; x < 512; ++x) {
      if (color.At(x, y, 0) == 255 && color.At(x, y, 1) == 255 && color.At(x, y, 2) == 255) ++white;
      if (color.At(x, y, 3) > 200 && x > 160 && x < 352) {
        if (y < 128) ++opaque_top;
        if (y >= 384) ++opaque_bottom;
      }
    }
  }
  EXPECT_GT(white, 512 * 512 / 2);
  EXPECT_GT(opaque_bottom, 5000);
  EXPECT_EQ(opaque_top, 0);

  const TgaImage grain = ReadTga(testing::SharedDataDir() / "lad" / "head_skingrain.tga");
  ASSERT_EQ(grain.width, 512);
  ASSERT_EQ(grain.height, 512);
  ASSERT_EQ(grain.channels, 1);
  double sum = 0.0, sum2 = 0.0;
  int lo = 255;
  for (uint8_t g : grain.pixels) {
    sum += g;
    sum2 += static_cast<double>(g) * g;
    lo = std::min<int>(lo, g);
  }
  const double n = static_cast<double>(grain.pixels.size());
  const double mean = sum / n;
  const double sd = std::sqrt(sum2 / n - mean * mean);
  // Near-white grain with darker shading (lips, nostrils, ears).
  EXPECT_GT(mean, 230.0);
  EXPECT_LT(mean, 255.0);
  EXPECT_GT(sd, 1.0);
  EXPECT_LT(lo, 150);
}

}  // namespace
}  // namespace headfit
