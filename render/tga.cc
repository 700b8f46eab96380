#include "render/tga.h"

#include <algorithm>

#include "core/error.h"
#include "core/file_util.h"

namespace headfit {
namespace {

constexpr size_t kHeaderBytes = 18;

// Image types (TGA 2.0 specification, field 3).
constexpr int kTrueColor = 2;
constexpr int kGrey = 3;
constexpr int kRleTrueColor = 10;
constexpr int kRleGrey = 11;

// Descriptor bits (field 5.6).
constexpr int kRightToLeft = 0x10;
constexpr int kTopToBottom = 0x20;
constexpr int kInterleaving = 0xc0;

int Le16(const std::string& bytes, size_t at) {
  return static_cast<uint8_t>(bytes[at]) | (static_cast<uint8_t>(bytes[at + 1]) << 8);
}

[[noreturn]] void Fail(const std::string& source, size_t offset, const std::string& what) {
  throw InputError(source + ": TGA at byte offset " + std::to_string(offset) + ": " + what);
}

}  // namespace

TgaImage ParseTga(const std::string& bytes, const std::string& source) {
  if (bytes.size() < kHeaderBytes) {
    Fail(source, 0,
         "file ends inside the 18-byte header (" + std::to_string(bytes.size()) + " bytes)");
  }
  const int id_length = static_cast<uint8_t>(bytes[0]);
  const int colormap_type = static_cast<uint8_t>(bytes[1]);
  const int image_type = static_cast<uint8_t>(bytes[2]);
  const int colormap_length = Le16(bytes, 5);
  const int colormap_entry_bits = static_cast<uint8_t>(bytes[7]);
  const int width = Le16(bytes, 12);
  const int height = Le16(bytes, 14);
  const int bits = static_cast<uint8_t>(bytes[16]);
  const int descriptor = static_cast<uint8_t>(bytes[17]);

  const bool rle = image_type == kRleTrueColor || image_type == kRleGrey;
  const bool grey = image_type == kGrey || image_type == kRleGrey;
  if (!grey && image_type != kTrueColor && image_type != kRleTrueColor) {
    Fail(source, 2,
         "image type " + std::to_string(image_type) +
             " is not supported (only 2, 3, 10 and 11: true-colour or "
             "greyscale, raw or run-length)");
  }
  if (colormap_type > 1) {
    Fail(source, 1, "colour map type " + std::to_string(colormap_type) + " is invalid");
  }
  if (grey ? bits != 8 : (bits != 24 && bits != 32)) {
    Fail(source, 16,
         std::to_string(bits) + " bits per pixel is not supported for " +
             (grey ? "greyscale (only 8)" : "true-colour (only 24 and 32)"));
  }
  if ((descriptor & kInterleaving) != 0) {
    Fail(source, 17, "interleaved rows are not supported");
  }
  if (width < 1 || height < 1 || width > kMaxTgaSide || height > kMaxTgaSide) {
    Fail(source, 12,
         "image size " + std::to_string(width) + " x " + std::to_string(height) +
             " is outside 1.." + std::to_string(kMaxTgaSide));
  }

  size_t offset = kHeaderBytes + static_cast<size_t>(id_length);
  if (colormap_type == 1) {
    // A true-colour file may still carry a (useless) colour map: skip it.
    offset +=
        static_cast<size_t>(colormap_length) * ((static_cast<size_t>(colormap_entry_bits) + 7) / 8);
  }
  if (offset > bytes.size()) {
    Fail(source, kHeaderBytes, "file ends inside the image ID or colour map");
  }

  const int file_channels = bits / 8;
  const size_t pixel_count = static_cast<size_t>(width) * height;
  // Every pixel needs at least this many file bytes: raw, all of its own;
  // run-length, a packet header and one value per 128 pixels. Checking
  // this before allocating keeps a lying header from claiming gigabytes.
  const size_t remaining = bytes.size() - offset;
  const size_t packet_bytes = 1 + static_cast<size_t>(file_channels);
  const size_t min_bytes =
      rle ? (pixel_count + 127) / 128 * packet_bytes : pixel_count * file_channels;
  if (remaining < min_bytes) {
    Fail(source, offset,
         "file ends inside the pixel data (" + std::to_string(width) + " x " +
             std::to_string(height) + " at " + std::to_string(bits) + " bits needs at least " +
             std::to_string(min_bytes) + " bytes, " + std::to_string(remaining) + " left)");
  }

  // Decode to the file's own pixel order and channel layout first.
  std::vector<uint8_t> raw(pixel_count * file_channels);
  if (!rle) {
    std::copy(bytes.begin() + static_cast<std::ptrdiff_t>(offset),
              bytes.begin() + static_cast<std::ptrdiff_t>(offset + raw.size()), raw.begin());
  } else {
    size_t pixel = 0;
    while (pixel < pixel_count) {
      if (offset >= bytes.size()) {
        Fail(source, offset,
             "file ends inside the run-length data after " + std::to_string(pixel) + " of " +
                 std::to_string(pixel_count) + " pixels");
      }
      const int header = static_cast<uint8_t>(bytes[offset]);
      const size_t count = static_cast<size_t>(header & 0x7f) + 1;
      const bool run = (header & 0x80) != 0;
      if (pixel + count > pixel_count) {
        Fail(source, offset,
             "run-length packet of " + std::to_string(count) + " pixels overruns the image (" +
                 std::to_string(pixel_count - pixel) + " left)");
      }
      const size_t payload = run ? file_channels : count * file_channels;
      if (bytes.size() - offset - 1 < payload) {
        Fail(source, offset, "file ends inside a run-length packet");
      }
      const char* value = bytes.data() + offset + 1;
      uint8_t* out = raw.data() + pixel * file_channels;
      if (run) {
        for (size_t i = 0; i < count; ++i) {
          for (int c = 0; c < file_channels; ++c)
            out[i * file_channels + c] = static_cast<uint8_t>(value[c]);
        }
      } else {
        for (size_t i = 0; i < payload; ++i) out[i] = static_cast<uint8_t>(value[i]);
      }
      offset += 1 + payload;
      pixel += count;
    }
  }

  // Reorder to rows top-down, left to right, and BGR(A) to RGB(A).
  TgaImage image;
  image.width = width;
  image.height = height;
  image.channels = file_channels;
  image.pixels.resize(raw.size());
  const bool top_down = (descriptor & kTopToBottom) != 0;
  const bool right_to_left = (descriptor & kRightToLeft) != 0;
  for (int y = 0; y < height; ++y) {
    const int file_row = top_down ? y : height - 1 - y;
    for (int x = 0; x < width; ++x) {
      const int file_column = right_to_left ? width - 1 - x : x;
      const uint8_t* in =
          &raw[(static_cast<size_t>(file_row) * width + file_column) * file_channels];
      uint8_t* out = &image.pixels[(static_cast<size_t>(y) * width + x) * file_channels];
      if (grey) {
        out[0] = in[0];
      } else {
        out[0] = in[2];
        out[1] = in[1];
        out[2] = in[0];
        if (file_channels == 4) out[3] = in[3];
      }
    }
  }
  return image;
}

TgaImage ReadTga(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) {
    throw InputError(path.string() + ": TGA file not found");
  }
  return ParseTga(ReadFileToString(path), path.string());
}

}  // namespace headfit
