// ingest: PHOTOS_DIR -> WORK_DIR/ingest/images.json
//
//   {"format": "headfit-images/1", "photos_dir": ..., "image_dir": ...,
//    "images": [
//     {"name", "path", "source_path", "width", "height", "sha256", "format",
//      "orientation", "upright_copy", "focal_px" (or null), "focal_source",
//      "exif": {...}, "fx", "fy", "cx", "cy", "camera_from_world"
//      (from the sidecar)}],
//    "skipped": [{"name", "reason"}]}
//
// Every later stage and COLMAP read a photo at "path", inside "image_dir",
// upright. A photo stored turned (EXIF or TIFF Orientation other than 1, as
// phones save portrait shots) is turned upright once here: when any is,
// image_dir is WORK_DIR/ingest/images/, holding the upright copies (PNG-coded
// under the photo's own name: lossless, no second JPEG generation) and
// symbolic links to the photos that were upright already, so that COLMAP
// sees one folder. Otherwise image_dir is the photo folder itself. "width"
// and "height" are the upright image's; "source_path" is the user's file.
// Sidecar intrinsics and annotations (.pts) refer to the upright image, as
// every viewer shows it.
// Intrinsics (and, for a known rig, poses) may come from a sidecar
// PHOTOS_DIR/intrinsics.json, {"images": {name: {"fx","fy","cx","cy",
// ["camera_from_world": 4x4 row-major]}}}, which `headfit synth` writes
// because PNG has no EXIF.
#include <algorithm>
#include <cctype>
#include <map>

#include "calibration/image_set.h"
#include "core/error.h"
#include "core/log.h"
#include "pipeline/image_info.h"
#include "pipeline/stage.h"
#include "pipeline/workspace.h"
#include "render/image_codec.h"

namespace headfit {
namespace {

struct IngestOptions {
  // Fewer readable images than this is an error.
  int min_images = 2;
  // Larger images (width * height) are refused before decoding.
  long long max_pixels = 100000000;
  // Sensor width for EXIF focal lengths without focal-plane data (0: unknown).
  double sensor_width_mm = 0.0;

  static const OptionSchema<IngestOptions>& Schema() {
    using O = IngestOptions;
    static const OptionSchema<O> schema =
        OptionSchema<O>("ingest")
            .Number("min_images", &O::min_images, Range::AtLeast(1),
                    "Fewer readable photos than this is an error.")
            .Number("max_pixels", &O::max_pixels, Range::AtLeast(1),
                    "Larger photos (width x height) are refused before they are decoded.")
            .Number("sensor_width_mm", &O::sensor_width_mm, Range::AtLeast(0),
                    "Sensor width for EXIF focal lengths without focal-plane data or a 35 mm "
                    "equivalent (0: unknown, COLMAP estimates the focal length).");
    return schema;
  }
  static IngestOptions FromConfig(const Config& config) {
    return ReadOptions<IngestOptions>(config);
  }
  void Check() const { Schema().CheckValues(*this); }
};

bool IsImageExtension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".tif" || ext == ".tiff" ||
         ext == ".ppm";
}

// Truncation that decoders forgive silently (they fill the rest with grey).
void CheckComplete(const std::string& bytes, const ImageHeader& header, const std::string& source) {
  if (header.format == "jpeg") {
    size_t end = bytes.size();
    while (end > 0 && (bytes[end - 1] == '\0' || bytes[end - 1] == '\n')) --end;
    if (end < 2 || uint8_t(bytes[end - 2]) != 0xFF || uint8_t(bytes[end - 1]) != 0xD9) {
      throw InputError(source + ": truncated JPEG (no end-of-image marker)");
    }
  } else if (header.format == "png") {
    if (bytes.size() < 12 || bytes.compare(bytes.size() - 8, 4, "IEND") != 0) {
      throw InputError(source + ": truncated PNG (no IEND chunk)");
    }
  }
}

// Decodes a photo. libjpeg decodes damaged data anyway (filling in grey)
// and says so only in a warning ("Corrupt JPEG data: ..."); the codec catches
// what libjpeg and libpng report (nothing reaches stderr): damage makes the
// photo unusable (InputError), any other message becomes a warning naming
// the photo. The pixels come as stored (the caller turns them upright).
cv::Mat DecodePhoto(const std::string& bytes, const std::string& source, long long max_pixels) {
  const auto first_line = [](const std::string& message) {
    std::string line = message.substr(0, message.find('\n'));
    if (line.size() > 200) line = line.substr(0, 200) + "...";
    return line;
  };
  DecodedImage decoded = DecodeImage(bytes, source, PixelFormat::kBgr, max_pixels);
  if (!decoded.damage.empty()) {
    throw InputError(source + ": corrupt image data (" + first_line(decoded.damage) + ")");
  }
  if (!decoded.warnings.empty()) {
    LogWarning(source + ": the image decoder says: " + first_line(decoded.warnings.front()));
  }
  return decoded.pixels;
}

Json ReadSidecar(const fs::path& photos_dir) {
  const fs::path path = photos_dir / "intrinsics.json";
  if (!fs::exists(path)) return Json::object();
  const Json json = ReadJsonFile(path);
  if (!json.is_object() || !json.contains("images") || !json["images"].is_object()) {
    throw InputError(path.string() + ": expected {\"images\": {name: {fx, fy, cx, cy}}}");
  }
  for (auto it = json["images"].begin(); it != json["images"].end(); ++it) {
    for (const char* key : {"fx", "fy", "cx", "cy"}) {
      if (!it.value().contains(key) || !it.value()[key].is_number() ||
          !(it.value()[key].get<double>() > 0)) {
        throw InputError(path.string() + ": image '" + it.key() + "' needs a positive '" + key +
                         "'");
      }
    }
    if (it.value().contains("camera_from_world")) {
      const Json& m = it.value()["camera_from_world"];
      bool ok = m.is_array() && m.size() == 4;
      for (size_t r = 0; ok && r < 4; ++r) {
        ok = m[r].is_array() && m[r].size() == 4;
        for (size_t c = 0; ok && c < 4; ++c) ok = m[r][c].is_number();
      }
      if (!ok) {
        throw InputError(path.string() + ": image '" + it.key() +
                         "': camera_from_world must be 4 rows of 4 numbers");
      }
    }
  }
  return json["images"];
}

}  // namespace

void CheckIngestOptions(const Config& config) { IngestOptions::FromConfig(config); }
const OptionList& IngestOptionSchema() { return IngestOptions::Schema(); }

std::vector<fs::path> ListPhotoFiles(const fs::path& photos_dir) {
  std::vector<fs::path> files;
  std::error_code ec;
  if (!fs::is_directory(photos_dir, ec)) {
    throw InputError(photos_dir.string() + ": photo folder does not exist");
  }
  for (const auto& entry : fs::directory_iterator(photos_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    if (entry.is_regular_file(ec) && IsImageExtension(entry.path())) {
      files.push_back(entry.path());
    }
  }
  if (ec) throw InputError(photos_dir.string() + ": cannot list folder: " + ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

std::string PhotoListingHash(const fs::path& photos_dir) {
  std::string listing;
  std::error_code ec;
  if (!fs::is_directory(photos_dir, ec)) return "";
  for (const fs::path& file : ListPhotoFiles(photos_dir)) {
    listing += file.filename().string() + "\t" + std::to_string(fs::file_size(file, ec)) + "\n";
  }
  return Sha256Hex(listing);
}

namespace {

// One photo's record of images.json: read, checked (size, completeness,
// decodable, not a duplicate), turned upright into `upright_dir` when stored
// turned, with its EXIF and sidecar camera. InputError when it is unusable.
Json IngestPhoto(const fs::path& file, const IngestOptions& options, const Json& sidecar,
                 const fs::path& upright_dir, std::map<std::string, std::string>* first_with_hash) {
  const std::string name = file.filename().string();
  const std::string bytes = ReadFileToString(file);
  const ImageHeader header = ParseImageHeader(bytes, file.string());
  if (static_cast<long long>(header.width) * header.height > options.max_pixels) {
    throw InputError(file.string() + ": image claims " + std::to_string(header.width) + "x" +
                     std::to_string(header.height) + " pixels, more than ingest.max_pixels");
  }
  CheckComplete(bytes, header, file.string());
  const cv::Mat stored = DecodePhoto(bytes, file.string(), options.max_pixels);
  if (stored.cols != header.width || stored.rows != header.height) {
    throw InputError(file.string() + ": decoded size differs from its header");
  }
  const std::string sha = Sha256Hex(bytes);
  if (const auto it = first_with_hash->find(sha); it != first_with_hash->end()) {
    throw InputError(file.string() + ": duplicate of " + it->second);
  }
  (*first_with_hash)[sha] = name;

  const ExifInfo exif = ParseExif(bytes);
  const fs::path source_path = fs::absolute(file).lexically_normal();
  Json record = {{"name", name},
                 {"path", source_path.string()},
                 {"source_path", source_path.string()},
                 {"width", header.width},
                 {"height", header.height},
                 {"format", header.format},
                 {"sha256", sha},
                 {"orientation", exif.orientation},
                 {"upright_copy", false},
                 {"focal_px", nullptr}};
  if (exif.orientation != 1) {
    const cv::Mat upright = UprightFromStored(stored, exif.orientation);
    fs::create_directories(upright_dir);
    WriteFileAtomic(upright_dir / name, EncodePng(upright, PngCompression::kFast));
    record["path"] = (upright_dir / name).string();
    record["width"] = upright.cols;
    record["height"] = upright.rows;
    record["upright_copy"] = true;
    LogVerbose(file.string() + ": EXIF orientation " + std::to_string(exif.orientation) +
               ", turned upright (" + std::to_string(upright.cols) + "x" +
               std::to_string(upright.rows) + ")");
  }
  Json exif_json = Json::object();
  if (exif.focal_mm) exif_json["focal_mm"] = *exif.focal_mm;
  if (exif.focal_35mm) exif_json["focal_35mm"] = *exif.focal_35mm;
  if (!exif.make.empty()) exif_json["make"] = exif.make;
  if (!exif.model.empty()) exif_json["model"] = exif.model;
  record["exif"] = exif_json;
  if (auto focal =
          FocalLengthInPixels(exif, header.width, header.height, options.sensor_width_mm)) {
    record["focal_px"] = focal->focal_px;
    record["focal_source"] = focal->source;
  }
  if (sidecar.contains(name)) {
    const Json& s = sidecar[name];
    for (const char* key : {"fx", "fy", "cx", "cy"}) record[key] = s[key];
    record["focal_px"] = 0.5 * (s["fx"].get<double>() + s["fy"].get<double>());
    record["focal_source"] = "intrinsics.json";
    if (s.contains("camera_from_world")) record["camera_from_world"] = s["camera_from_world"];
  }
  return record;
}

// InputError when fewer photos than ingest.min_images are usable.
void RequireEnoughPhotos(const Json& images, const Json& skipped, size_t num_files,
                         const IngestOptions& options, const StageContext& context) {
  if (static_cast<int>(images.size()) < options.min_images) {
    // One error naming the skipped files, not a warning per file before it.
    std::string reasons;
    constexpr size_t kMaxNamed = 4;
    for (size_t i = 0; i < skipped.size(); ++i) {
      const std::string reason = skipped[i]["reason"].get<std::string>();
      LogVerbose("skipped " + reason);  // the stage log has them all
      if (i < kMaxNamed) reasons += (reasons.empty() ? "" : "; ") + reason;
    }
    if (skipped.size() > kMaxNamed) {
      reasons += "; and " + std::to_string(skipped.size() - kMaxNamed) + " more in " +
                 (context.stage_dir / "log.txt").string();
    }
    throw InputError(context.photos_dir.string() + ": only " + std::to_string(images.size()) +
                     " usable photo(s) of " + std::to_string(num_files) +
                     ", ingest.min_images is " + std::to_string(options.min_images) +
                     "; add photos or replace the unusable ones" +
                     (reasons.empty() ? std::string() : " (" + reasons + ")"));
  }
}

// The folder every later stage reads the photos from: the photo folder, or
// when any photo was stored turned, upright_dir with its upright copies and
// links to the others (records' "path" then points there). Returns it and
// the number turned.
fs::path ChooseImageDir(const fs::path& photos_dir, const fs::path& upright_dir, Json* images,
                        int* turned) {
  int num_turned = 0;
  for (const Json& record : *images) num_turned += record["upright_copy"].get<bool>() ? 1 : 0;
  fs::path image_dir = photos_dir;
  if (num_turned > 0) {
    image_dir = fs::absolute(upright_dir).lexically_normal();
    for (Json& record : *images) {
      const fs::path in_dir = image_dir / record["name"].get<std::string>();
      if (!record["upright_copy"].get<bool>()) {
        std::error_code ec;
        fs::create_symlink(record["source_path"].get<std::string>(), in_dir, ec);
        if (ec) {
          throw StageError(in_dir.string() + ": cannot link to the photo: " + ec.message());
        }
      }
      record["path"] = in_dir.string();
    }
    LogInfo("ingest: " + std::to_string(num_turned) +
            " photo(s) stored turned (EXIF orientation), used upright from " + image_dir.string());
  }
  *turned = num_turned;
  return image_dir;
}

}  // namespace

void RunIngestStage(StageContext& context) {
  const IngestOptions options = IngestOptions::FromConfig(*context.config);
  const std::vector<fs::path> files = ListPhotoFiles(context.photos_dir);
  if (files.empty()) {
    throw InputError(context.photos_dir.string() +
                     ": no photos found (expected .jpg, .jpeg, .png, .tif, .tiff or .ppm files); "
                     "put 10-30 photos of the head in this folder");
  }
  const Json sidecar = ReadSidecar(context.photos_dir);
  if (fs::exists(context.photos_dir / "intrinsics.json")) {
    context.AddInput(context.photos_dir / "intrinsics.json");
  }

  // No upright copy of an earlier run may stand for a photo since changed.
  const fs::path upright_dir = context.stage_dir / "images";
  fs::remove_all(upright_dir);

  Json images = Json::array();
  Json skipped = Json::array();
  std::map<std::string, std::string> first_with_hash;
  Progress progress("ingest", static_cast<int>(files.size()));
  for (const fs::path& file : files) {
    const std::string name = file.filename().string();
    try {
      const Json record = IngestPhoto(file, options, sidecar, upright_dir, &first_with_hash);
      images.push_back(record);
      context.AddInput(file);
    } catch (const InputError& e) {
      skipped.push_back({{"name", name}, {"reason", e.what()}});
    }
    progress.Step();
  }
  RequireEnoughPhotos(images, skipped, files.size(), options, context);
  for (const Json& skip : skipped) {
    LogWarning(skip["reason"].get<std::string>() + " (skipped)");
  }
  const fs::path photos_dir = fs::absolute(context.photos_dir).lexically_normal();
  int num_turned = 0;
  const fs::path image_dir = ChooseImageDir(photos_dir, upright_dir, &images, &num_turned);
  const Json out = {{"format", kImagesFormat.Tag()},
                    {"photos_dir", photos_dir.string()},
                    {"image_dir", image_dir.string()},
                    {"images", images},
                    {"skipped", skipped}};
  WriteJsonFile(context.stage_dir / "images.json", out);
  context.summary = {{"num_images", images.size()},
                     {"num_skipped", skipped.size()},
                     {"num_turned_upright", num_turned},
                     {"listing_sha256", PhotoListingHash(context.photos_dir)}};
  LogInfo("ingest: " + std::to_string(images.size()) + " image(s), " +
          std::to_string(skipped.size()) + " skipped");
}

}  // namespace headfit
