#include "pipeline/image_info.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <vector>

#include "core/error.h"

namespace headfit {
namespace {

uint32_t BigEndian32(std::string_view b, size_t at) {
  return (uint32_t(uint8_t(b[at])) << 24) | (uint32_t(uint8_t(b[at + 1])) << 16) |
         (uint32_t(uint8_t(b[at + 2])) << 8) | uint32_t(uint8_t(b[at + 3]));
}
uint16_t BigEndian16(std::string_view b, size_t at) {
  return uint16_t((uint8_t(b[at]) << 8) | uint8_t(b[at + 1]));
}

// A bounds-checked reader of TIFF structures (EXIF is a TIFF inside APP1).
class TiffReader {
 public:
  explicit TiffReader(std::string_view data) : data_(data) {
    if (data_.size() >= 8 && data_.substr(0, 2) == "II") little_ = true;
    valid_ = data_.size() >= 8 && (data_.substr(0, 2) == "II" || data_.substr(0, 2) == "MM") &&
             U16(2) == 42;
  }
  bool valid() const { return valid_; }
  uint32_t FirstIfd() const { return U32(4); }
  bool InRange(size_t at, size_t size) const {
    return at <= data_.size() && size <= data_.size() - at;
  }
  uint16_t U16(size_t at) const {
    if (!InRange(at, 2)) return 0;
    const uint8_t a = uint8_t(data_[at]), b = uint8_t(data_[at + 1]);
    return little_ ? uint16_t(a | (b << 8)) : uint16_t((a << 8) | b);
  }
  uint32_t U32(size_t at) const {
    if (!InRange(at, 4)) return 0;
    const uint32_t lo = U16(at), hi = U16(at + 2);
    return little_ ? (lo | (hi << 16)) : ((lo << 16) | hi);
  }

  struct Entry {
    uint16_t tag = 0, type = 0;
    uint32_t count = 0;
    size_t value_at = 0;  // where the value (or the pointer) is
  };
  // Entries of the IFD at `offset`; empty when out of range.
  std::vector<Entry> ReadIfd(uint32_t offset) const {
    std::vector<Entry> entries;
    if (!InRange(offset, 2)) return entries;
    const uint16_t count = U16(offset);
    for (uint16_t i = 0; i < count && i < 1000; ++i) {
      const size_t at = offset + 2 + 12u * i;
      if (!InRange(at, 12)) break;
      entries.push_back({U16(at), U16(at + 2), U32(at + 4), at + 8});
    }
    return entries;
  }
  std::optional<double> Number(const Entry& e) const {
    if (e.count < 1) return std::nullopt;
    if (e.type == 3) return U16(e.value_at);  // SHORT
    if (e.type == 4) return U32(e.value_at);  // LONG
    if (e.type == 5 || e.type == 10) {        // (S)RATIONAL, by pointer
      const uint32_t at = U32(e.value_at);
      if (!InRange(at, 8)) return std::nullopt;
      const double num = e.type == 5 ? double(U32(at)) : double(int32_t(U32(at)));
      const double den = e.type == 5 ? double(U32(at + 4)) : double(int32_t(U32(at + 4)));
      if (den == 0) return std::nullopt;
      return num / den;
    }
    return std::nullopt;
  }
  std::string Text(const Entry& e) const {
    if (e.type != 2 || e.count == 0) return "";
    const size_t at = e.count <= 4 ? e.value_at : U32(e.value_at);
    if (!InRange(at, e.count)) return "";
    std::string text(data_.substr(at, e.count));
    text.erase(std::find(text.begin(), text.end(), '\0'), text.end());
    while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
    return text;
  }

 private:
  std::string_view data_;
  bool little_ = false;
  bool valid_ = false;
};

// A pixel count from a file field, clamped so that a hostile value cannot
// overflow int (found by fuzz_image_header).
int ToDimension(double value) {
  if (!(value > 0)) return 0;
  return value >= double(1 << 30) ? (1 << 30) : static_cast<int>(value);
}

ExifInfo ParseTiffExif(std::string_view tiff) {
  ExifInfo info;
  TiffReader reader(tiff);
  if (!reader.valid()) return info;
  uint32_t exif_ifd = 0;
  for (const auto& e : reader.ReadIfd(reader.FirstIfd())) {
    if (e.tag == 0x0112) info.orientation = std::clamp(int(reader.U16(e.value_at)), 1, 8);
    if (e.tag == 0x010F) info.make = reader.Text(e);
    if (e.tag == 0x0110) info.model = reader.Text(e);
    if (e.tag == 0x8769) exif_ifd = reader.U32(e.value_at);
  }
  if (exif_ifd == 0) return info;
  std::optional<double> plane_resolution;
  int plane_unit = 2;  // inches, the EXIF default
  for (const auto& e : reader.ReadIfd(exif_ifd)) {
    if (e.tag == 0x920A) info.focal_mm = reader.Number(e);
    if (e.tag == 0xA405) info.focal_35mm = reader.Number(e);
    if (e.tag == 0xA20E) plane_resolution = reader.Number(e);
    if (e.tag == 0xA210) plane_unit = reader.U16(e.value_at);
    if (e.tag == 0xA002) {
      if (auto v = reader.Number(e)) info.pixel_x_dimension = ToDimension(*v);
    }
  }
  if (plane_resolution && *plane_resolution > 0) {
    const double mm_per_unit = plane_unit == 3 ? 10.0 : plane_unit == 4 ? 1.0 : 25.4;
    info.focal_plane_px_per_mm = *plane_resolution / mm_per_unit;
  }
  if (info.focal_mm && !(*info.focal_mm > 0)) info.focal_mm.reset();
  if (info.focal_35mm && !(*info.focal_35mm > 0)) info.focal_35mm.reset();
  return info;
}

}  // namespace

ImageHeader ParseImageHeader(std::string_view b, const std::string& source) {
  ImageHeader header;
  if (b.empty()) throw InputError(source + ": empty file (0 bytes)");
  if (b.size() >= 24 && b.substr(0, 8) == std::string_view("\x89PNG\r\n\x1a\n", 8)) {
    if (b.substr(12, 4) != "IHDR") throw InputError(source + ": corrupt PNG (no IHDR)");
    header = {"png", ToDimension(BigEndian32(b, 16)), ToDimension(BigEndian32(b, 20))};
  } else if (b.size() >= 4 && uint8_t(b[0]) == 0xFF && uint8_t(b[1]) == 0xD8) {
    header.format = "jpeg";
    size_t at = 2;
    while (at + 4 <= b.size()) {
      if (uint8_t(b[at]) != 0xFF) throw InputError(source + ": corrupt JPEG (bad marker)");
      const uint8_t marker = uint8_t(b[at + 1]);
      if (marker == 0xFF) {
        ++at;
        continue;
      }  // fill byte
      if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7)) {
        at += 2;
        continue;
      }
      const uint16_t length = BigEndian16(b, at + 2);
      const bool is_sof =
          marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
      if (is_sof) {
        if (at + 9 > b.size()) break;
        header.height = BigEndian16(b, at + 5);
        header.width = BigEndian16(b, at + 7);
        break;
      }
      if (length < 2) throw InputError(source + ": corrupt JPEG (bad segment length)");
      at += 2 + length;
    }
    if (header.width == 0)
      throw InputError(source + ": corrupt or truncated JPEG (no frame header)");
  } else if (b.size() >= 2 && b[0] == 'P' && (b[1] == '3' || b[1] == '5' || b[1] == '6')) {
    header.format = "ppm";
    // Magic, then width, height and maxval separated by whitespace/comments.
    size_t at = 2;
    int values[2] = {0, 0};
    for (int k = 0; k < 2; ++k) {
      while (at < b.size() && (std::isspace(uint8_t(b[at])) || b[at] == '#')) {
        if (b[at] == '#') {
          while (at < b.size() && b[at] != '\n') ++at;
        } else {
          ++at;
        }
      }
      long long v = 0;
      size_t digits = 0;
      while (at < b.size() && std::isdigit(uint8_t(b[at])) && digits < 10) {
        v = v * 10 + (b[at] - '0');
        ++at;
        ++digits;
      }
      if (digits == 0) throw InputError(source + ": corrupt PPM header");
      values[k] = int(std::min<long long>(v, 1 << 30));
    }
    header.width = values[0];
    header.height = values[1];
  } else if (b.size() >= 8 && (b.substr(0, 4) == std::string_view("II*\0", 4) ||
                               b.substr(0, 4) == std::string_view("MM\0*", 4))) {
    header.format = "tiff";
    TiffReader reader(b);
    for (const auto& e : reader.ReadIfd(reader.FirstIfd())) {
      const auto v = reader.Number(e);
      if (e.tag == 256 && v) header.width = ToDimension(*v);
      if (e.tag == 257 && v) header.height = ToDimension(*v);
    }
    if (header.width == 0) throw InputError(source + ": corrupt TIFF (no image size)");
  } else {
    throw InputError(source + ": not a JPEG, PNG, TIFF or PPM image");
  }
  if (header.width <= 0 || header.height <= 0) {
    throw InputError(source + ": image header gives no valid size");
  }
  return header;
}

ExifInfo ParseExif(std::string_view b) {
  if (b.size() >= 8 && (b.substr(0, 2) == "II" || b.substr(0, 2) == "MM")) {
    return ParseTiffExif(b);
  }
  if (b.size() < 4 || uint8_t(b[0]) != 0xFF || uint8_t(b[1]) != 0xD8) return {};
  size_t at = 2;
  while (at + 4 <= b.size() && uint8_t(b[at]) == 0xFF) {
    const uint8_t marker = uint8_t(b[at + 1]);
    const uint16_t length = BigEndian16(b, at + 2);
    if (marker == 0xDA || length < 2) break;  // start of scan: no more metadata
    if (marker == 0xE1 && at + 4 + 6 <= b.size() &&
        b.substr(at + 4, 6) == std::string_view("Exif\0\0", 6)) {
      const size_t start = at + 10;
      const size_t end = std::min(b.size(), at + 2 + size_t(length));
      if (start < end) return ParseTiffExif(b.substr(start, end - start));
    }
    at += 2 + length;
  }
  return {};
}

std::optional<FocalEstimate> FocalLengthInPixels(const ExifInfo& exif, int width, int height,
                                                 double sensor_width_mm) {
  if (exif.focal_mm && exif.focal_plane_px_per_mm && *exif.focal_plane_px_per_mm > 0) {
    // The focal-plane resolution refers to the original width; rescale if
    // the photo was resized since.
    const double scale = exif.pixel_x_dimension && *exif.pixel_x_dimension > 0
                             ? double(width) / *exif.pixel_x_dimension
                             : 1.0;
    return FocalEstimate{*exif.focal_mm * *exif.focal_plane_px_per_mm * scale,
                         "exif focal plane resolution"};
  }
  if (exif.focal_mm && sensor_width_mm > 0) {
    return FocalEstimate{*exif.focal_mm / sensor_width_mm * width, "sensor width option"};
  }
  if (exif.focal_35mm) {
    // 35 mm equivalent: the long side of the image spans 36 mm.
    return FocalEstimate{*exif.focal_35mm / 36.0 * std::max(width, height), "35 mm equivalent"};
  }
  return std::nullopt;
}

}  // namespace headfit
