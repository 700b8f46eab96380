// Reading what a photo says about itself without decoding it: pixel size
// from the file header (so a 20000x20000 claim is refused before any
// allocation) and the EXIF focal length and orientation.
#ifndef HEADFIT_PIPELINE_IMAGE_INFO_H_
#define HEADFIT_PIPELINE_IMAGE_INFO_H_

#include <optional>
#include <string>
#include <string_view>

namespace headfit {

struct ImageHeader {
  std::string format;  // "png", "jpeg", "ppm", "tiff"
  int width = 0;
  int height = 0;
};

// Throws InputError (naming `source`) for a header that is not a supported
// image or is cut short.
ImageHeader ParseImageHeader(std::string_view bytes, const std::string& source);

struct ExifInfo {
  std::optional<double> focal_mm;               // FocalLength
  std::optional<double> focal_35mm;             // FocalLengthIn35mmFilm
  std::optional<double> focal_plane_px_per_mm;  // FocalPlaneXResolution
  std::optional<int> pixel_x_dimension;         // the width those refer to
  int orientation = 1;                          // 1..8, 1 = upright
  std::string make;
  std::string model;
};

// EXIF of a JPEG (APP1, read with libexif) or the tags of a TIFF file (read
// with libtiff); empty fields when absent or malformed.
ExifInfo ParseExif(std::string_view bytes);

// Focal length in pixels for an image `width` pixels wide, and how it was
// found ("exif focal plane", "sensor width", "35 mm equivalent"), if known.
struct FocalEstimate {
  double focal_px = 0.0;
  std::string source;
};
std::optional<FocalEstimate> FocalLengthInPixels(const ExifInfo& exif, int width, int height,
                                                 double sensor_width_mm);

}  // namespace headfit

#endif  // HEADFIT_PIPELINE_IMAGE_INFO_H_
