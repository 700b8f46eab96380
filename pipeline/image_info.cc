#include "pipeline/image_info.h"

#include <libexif/exif-data.h>
#include <tiffio.h>

#include <algorithm>
#include <cctype>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>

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

// A pixel count from a file field, clamped so that a hostile value cannot
// overflow int (found by fuzz_image_header).
int ToDimension(double value) {
  if (!(value > 0)) return 0;
  return value >= double(1 << 30) ? (1 << 30) : static_cast<int>(value);
}

// A text tag up to its first NUL, without trailing blanks (cameras pad).
std::string Trimmed(const char* text, size_t size) {
  std::string out(text, size);
  out.erase(std::find(out.begin(), out.end(), '\0'), out.end());
  while (!out.empty() && std::isspace(static_cast<unsigned char>(out.back()))) out.pop_back();
  return out;
}

// The focal-plane resolution in pixels per mm from the EXIF value and its
// unit (2 inches, the EXIF default; 3 cm; 4 mm).
std::optional<double> PerMm(std::optional<double> resolution, int unit) {
  if (!resolution || !(*resolution > 0)) return std::nullopt;
  return *resolution / (unit == 3 ? 10.0 : unit == 4 ? 1.0 : 25.4);
}

void DropNonPositiveFocals(ExifInfo* info) {
  if (info->focal_mm && !(*info->focal_mm > 0)) info->focal_mm.reset();
  if (info->focal_35mm && !(*info->focal_35mm > 0)) info->focal_35mm.reset();
}

// --- JPEG: libexif ---------------------------------------------------------

// The EXIF block ("Exif\0\0" and a TIFF structure) of a JPEG's APP1
// segment, empty if none. Found here rather than by libexif's own JPEG scan,
// which (measured with Debian's libexif 0.6.24) reads nothing when a comment
// (COM) or a table (DQT) segment precedes APP1 or when APP1 is cut short.
std::string_view JpegExifBlock(std::string_view b) {
  if (b.size() < 4 || uint8_t(b[0]) != 0xFF || uint8_t(b[1]) != 0xD8) return {};
  size_t at = 2;
  while (at + 4 <= b.size() && uint8_t(b[at]) == 0xFF) {
    const uint8_t marker = uint8_t(b[at + 1]);
    const uint16_t length = BigEndian16(b, at + 2);
    if (marker == 0xDA || length < 2) break;  // start of scan: no more metadata
    if (marker == 0xE1 && at + 4 + 6 <= b.size() &&
        b.substr(at + 4, 6) == std::string_view("Exif\0\0", 6)) {
      const size_t end = std::min(b.size(), at + 2 + size_t(length));
      return b.substr(at + 4, end - (at + 4));
    }
    at += 2 + length;
  }
  return {};
}

std::optional<double> ExifNumber(const ExifEntry* e, ExifByteOrder order) {
  if (e == nullptr || e->data == nullptr || e->components < 1) return std::nullopt;
  const size_t size = exif_format_get_size(e->format);
  if (size == 0 || e->size < size) return std::nullopt;
  switch (e->format) {
    case EXIF_FORMAT_SHORT:
      return exif_get_short(e->data, order);
    case EXIF_FORMAT_LONG:
      return exif_get_long(e->data, order);
    case EXIF_FORMAT_RATIONAL: {
      const ExifRational r = exif_get_rational(e->data, order);
      if (r.denominator == 0) return std::nullopt;
      return double(r.numerator) / double(r.denominator);
    }
    case EXIF_FORMAT_SRATIONAL: {
      const ExifSRational r = exif_get_srational(e->data, order);
      if (r.denominator == 0) return std::nullopt;
      return double(r.numerator) / double(r.denominator);
    }
    default:
      return std::nullopt;
  }
}

std::string ExifText(const ExifEntry* e) {
  if (e == nullptr || e->data == nullptr || e->format != EXIF_FORMAT_ASCII) return "";
  return Trimmed(reinterpret_cast<const char*>(e->data), e->size);
}

ExifInfo ParseExifBlock(std::string_view block) {
  ExifInfo info;
  std::unique_ptr<ExifData, void (*)(ExifData*)> data(exif_data_new(), exif_data_unref);
  if (!data || block.empty()) return info;
  // Following the specification would add the tags it requires, with
  // default values, to what the file says.
  exif_data_unset_option(data.get(), EXIF_DATA_OPTION_FOLLOW_SPECIFICATION);
  exif_data_load_data(data.get(), reinterpret_cast<const unsigned char*>(block.data()),
                      static_cast<unsigned int>(block.size()));
  const ExifByteOrder order = exif_data_get_byte_order(data.get());
  ExifContent* ifd0 = data->ifd[EXIF_IFD_0];
  ExifContent* exif = data->ifd[EXIF_IFD_EXIF];
  if (auto v = ExifNumber(exif_content_get_entry(ifd0, EXIF_TAG_ORIENTATION), order)) {
    info.orientation = static_cast<int>(std::clamp(*v, 1.0, 8.0));
  }
  info.make = ExifText(exif_content_get_entry(ifd0, EXIF_TAG_MAKE));
  info.model = ExifText(exif_content_get_entry(ifd0, EXIF_TAG_MODEL));
  info.focal_mm = ExifNumber(exif_content_get_entry(exif, EXIF_TAG_FOCAL_LENGTH), order);
  info.focal_35mm =
      ExifNumber(exif_content_get_entry(exif, EXIF_TAG_FOCAL_LENGTH_IN_35MM_FILM), order);
  if (auto v = ExifNumber(exif_content_get_entry(exif, EXIF_TAG_PIXEL_X_DIMENSION), order)) {
    info.pixel_x_dimension = ToDimension(*v);
  }
  const auto unit =
      ExifNumber(exif_content_get_entry(exif, EXIF_TAG_FOCAL_PLANE_RESOLUTION_UNIT), order);
  info.focal_plane_px_per_mm =
      PerMm(ExifNumber(exif_content_get_entry(exif, EXIF_TAG_FOCAL_PLANE_X_RESOLUTION), order),
            unit ? static_cast<int>(*unit) : 2);
  DropNonPositiveFocals(&info);
  return info;
}

// --- TIFF files: libtiff ---------------------------------------------------
//
// Not libexif: it does not take a TIFF file, and given one behind an EXIF
// header it reads only the first 64 KiB (the most an APP1 segment holds),
// while writers such as libtiff put IFD0 after the pixels (measured with
// libexif 0.6.24: an orientation 60000 bytes in is read, one 70000 bytes in
// is not). libtiff, which decodes these files anyway, reads the
// directories wherever they are. It ignores a PixelXDimension stored as
// SHORT (libtiff 4.5: "Wrong data type 3"), which EXIF allows; the focal
// plane resolution is then taken to refer to the file's own width.

struct TiffBytes {
  std::string_view bytes;
  toff_t at = 0;
  std::string error;
};

tmsize_t TiffRead(thandle_t handle, void* buffer, tmsize_t size) {
  auto* in = static_cast<TiffBytes*>(handle);
  if (size < 0 || in->at >= in->bytes.size()) return 0;
  const size_t n = std::min<size_t>(size_t(size), in->bytes.size() - size_t(in->at));
  std::memcpy(buffer, in->bytes.data() + in->at, n);
  in->at += n;
  return tmsize_t(n);
}
tmsize_t TiffWrite(thandle_t, void*, tmsize_t) { return -1; }
toff_t TiffSeek(thandle_t handle, toff_t offset, int whence) {
  auto* in = static_cast<TiffBytes*>(handle);
  const toff_t base = whence == SEEK_CUR ? in->at : whence == SEEK_END ? in->bytes.size() : 0;
  in->at = base + offset;
  return in->at;
}
int TiffClose(thandle_t) { return 0; }
toff_t TiffSize(thandle_t handle) { return static_cast<TiffBytes*>(handle)->bytes.size(); }
int TiffMap(thandle_t, void**, toff_t*) { return 0; }
void TiffUnmap(thandle_t, void*, toff_t) {}
// Kept for the error message instead of libtiff's default of stderr.
int TiffError(TIFF*, void* user, const char*, const char* format, va_list args) {
  auto* in = static_cast<TiffBytes*>(user);
  if (in->error.empty()) {
    char text[256];
    std::vsnprintf(text, sizeof(text), format, args);
    in->error = text;
  }
  return 1;
}
int TiffWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// A TIFF file in memory, its first directory read; get() is null (and
// error() says why) if libtiff cannot read it.
class TiffFile {
 public:
  explicit TiffFile(std::string_view bytes) {
    input_.bytes = bytes;
    TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
    if (options == nullptr) return;
    TIFFOpenOptionsSetErrorHandlerExtR(options, TiffError, &input_);
    TIFFOpenOptionsSetWarningHandlerExtR(options, TiffWarning, nullptr);
    tiff_ = TIFFClientOpenExt("image", "rm", &input_, TiffRead, TiffWrite, TiffSeek, TiffClose,
                              TiffSize, TiffMap, TiffUnmap, options);
    TIFFOpenOptionsFree(options);
  }
  ~TiffFile() {
    if (tiff_ != nullptr) TIFFClose(tiff_);
  }
  TiffFile(const TiffFile&) = delete;
  TiffFile& operator=(const TiffFile&) = delete;
  TIFF* get() const { return tiff_; }
  std::string error() const { return input_.error.empty() ? "unreadable" : input_.error; }

 private:
  TiffBytes input_;
  TIFF* tiff_ = nullptr;
};

std::string TiffText(TIFF* tiff, ttag_t tag) {
  const char* text = nullptr;
  if (!TIFFGetField(tiff, tag, &text) || text == nullptr) return "";
  return Trimmed(text, std::strlen(text));
}

// libtiff 4.5 hands EXIF rationals out as float; ask rather than assume.
std::optional<double> TiffRational(TIFF* tiff, ttag_t tag) {
  const TIFFField* field = TIFFFieldWithTag(tiff, tag);
  if (field == nullptr) return std::nullopt;
  if (TIFFFieldSetGetSize(field) == 8) {
    double value = 0;
    if (TIFFGetField(tiff, tag, &value)) return value;
  } else {
    float value = 0;
    if (TIFFGetField(tiff, tag, &value)) return value;
  }
  return std::nullopt;
}

ExifInfo ParseTiffFileExif(std::string_view bytes) {
  ExifInfo info;
  TiffFile file(bytes);
  TIFF* tiff = file.get();
  if (tiff == nullptr) return info;
  uint16_t orientation = 1;
  if (TIFFGetField(tiff, TIFFTAG_ORIENTATION, &orientation)) {
    info.orientation = std::clamp(int(orientation), 1, 8);
  }
  info.make = TiffText(tiff, TIFFTAG_MAKE);
  info.model = TiffText(tiff, TIFFTAG_MODEL);
  toff_t exif_offset = 0;
  if (!TIFFGetField(tiff, TIFFTAG_EXIFIFD, &exif_offset) ||
      !TIFFReadEXIFDirectory(tiff, exif_offset)) {
    return info;
  }
  info.focal_mm = TiffRational(tiff, EXIFTAG_FOCALLENGTH);
  uint16_t focal_35mm = 0;
  if (TIFFGetField(tiff, EXIFTAG_FOCALLENGTHIN35MMFILM, &focal_35mm)) info.focal_35mm = focal_35mm;
  uint32_t pixel_x = 0;
  if (TIFFGetField(tiff, EXIFTAG_PIXELXDIMENSION, &pixel_x)) {
    info.pixel_x_dimension = ToDimension(pixel_x);
  }
  uint16_t unit = 2;
  TIFFGetField(tiff, EXIFTAG_FOCALPLANERESOLUTIONUNIT, &unit);
  info.focal_plane_px_per_mm = PerMm(TiffRational(tiff, EXIFTAG_FOCALPLANEXRESOLUTION), unit);
  DropNonPositiveFocals(&info);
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
    TiffFile file(b);
    if (file.get() == nullptr) throw InputError(source + ": corrupt TIFF (" + file.error() + ")");
    uint32_t width = 0, height = 0;
    TIFFGetField(file.get(), TIFFTAG_IMAGEWIDTH, &width);
    TIFFGetField(file.get(), TIFFTAG_IMAGELENGTH, &height);
    header.width = ToDimension(width);
    header.height = ToDimension(height);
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
  if (b.size() >= 8 && (b.substr(0, 4) == std::string_view("II*\0", 4) ||
                        b.substr(0, 4) == std::string_view("MM\0*", 4))) {
    return ParseTiffFileExif(b);
  }
  return ParseExifBlock(JpegExifBlock(b));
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
