#include "calibration/reconstruction.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "calibration/colmap_model.h"
#include "calibration/colmap_runner.h"
#include "calibration/face_mask.h"
#include "core/config.h"
#include "core/error.h"
#include "core/file_format.h"
#include "core/file_util.h"
#include "core/log.h"
#include "core/mesh.h"
#include "core/statistics.h"
#include "render/image_codec.h"

namespace headfit {

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// How different two photos' 68-landmark layouts are, independent of where
// the face is in the photo, its size and its in-plane rotation: the RMS
// distance of the landmarks (common to both, at least 30) after 2D
// Procrustes alignment, in units of their RMS radius. Neighbouring views of
// the sample set (13.6 degrees apart) differ by 0.16; one view photographed
// again, with pixel noise, by about 0.
std::optional<double> LandmarkLayoutDifference(const ImageLandmarks& a, const ImageLandmarks& b) {
  std::vector<Eigen::Vector2d> p, q;
  for (int k = 0; k < kNumLandmarks; ++k) {
    if (a.points[k] && b.points[k]) {
      p.push_back(a.points[k]->xy);
      q.push_back(b.points[k]->xy);
    }
  }
  if (p.size() < 30) return std::nullopt;
  const auto normalise = [](std::vector<Eigen::Vector2d>* points) {
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (const auto& x : *points) centre += x;
    centre /= static_cast<double>(points->size());
    double squared = 0;
    for (auto& x : *points) {
      x -= centre;
      squared += x.squaredNorm();
    }
    const double radius = std::sqrt(squared / static_cast<double>(points->size()));
    for (auto& x : *points) x /= radius > 0 ? radius : 1.0;
  };
  normalise(&p);
  normalise(&q);
  // With unit RMS radii, min over rotations R of sum |R p - q|^2 is
  // 2n - 2 |sum (p.q, p x q)|.
  double dot = 0, cross = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    dot += p[i].dot(q[i]);
    cross += p[i].x() * q[i].y() - p[i].y() * q[i].x();
  }
  const double n = static_cast<double>(p.size());
  return std::sqrt(std::max(0.0, 2.0 - 2.0 * std::hypot(dot, cross) / n));
}

// Below this layout difference between every pair of photos, they were all
// taken from one viewpoint (about 2 degrees of head turn at most).
constexpr double kOneViewpointLayoutDifference = 0.02;

// Fails before COLMAP runs when every photo shows the face from the same
// direction: SfM would register at most a degenerate pair and report "too
// few photos registered", which does not say what is wrong.
void CheckViewpointsDiffer(const ImageSet& images,
                           const std::map<std::string, ImageLandmarks>& landmarks) {
  std::vector<const ImageLandmarks*> found;
  for (const auto& photo : images.images) {
    const auto it = landmarks.find(photo.name);
    if (it == landmarks.end() || it->second.NumFound() < 30) return;  // cannot tell
    found.push_back(&it->second);
  }
  if (found.size() < 2) return;
  double largest = 0;
  for (size_t i = 0; i < found.size(); ++i) {
    for (size_t j = i + 1; j < found.size(); ++j) {
      const auto difference = LandmarkLayoutDifference(*found[i], *found[j]);
      if (!difference) return;
      largest = std::max(largest, *difference);
    }
  }
  if (largest >= kOneViewpointLayoutDifference) return;
  char percent[32];
  std::snprintf(percent, sizeof(percent), "%.2f", 100 * largest);
  throw InputError(images.photos_dir.string() + ": all " + std::to_string(found.size()) +
                   " photos show the face from the same direction (their landmark layouts "
                   "differ by at most " +
                   percent +
                   " %, views 15 degrees apart by about 16 %); a 3D reconstruction needs "
                   "photos from around the head: take one every 15-30 degrees");
}

// Sets --key value, replacing an earlier value of the same key.
void SetArg(ColmapArgs* args, const std::string& key, const std::string& value) {
  for (auto& [k, v] : *args) {
    if (k == key) {
      v = value;
      return;
    }
  }
  args->emplace_back(key, value);
}

void ApplyUserArgs(ColmapArgs* args, const std::vector<std::string>& user, const std::string& key) {
  for (const auto& assignment : user) {
    const auto equals = assignment.find('=');
    if (equals == std::string::npos || equals == 0) {
      throw InputError("option '" + key + "': entry '" + assignment +
                       "' must be 'Section.option=value'");
    }
    SetArg(args, assignment.substr(0, equals), assignment.substr(equals + 1));
  }
}

std::string FormatDouble(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.10g", value);
  return buffer;
}

// COLMAP parameters of `model` for known intrinsics (COLMAP pixel convention).
std::vector<double> ColmapParams(const std::string& model, const CameraIntrinsics& k) {
  const double f = 0.5 * (k.fx + k.fy);
  const double cx = k.cx + kColmapPixelOffset, cy = k.cy + kColmapPixelOffset;
  if (model == "SIMPLE_PINHOLE") return {f, cx, cy};
  if (model == "PINHOLE") return {k.fx, k.fy, cx, cy};
  if (model == "SIMPLE_RADIAL") return {f, cx, cy, k.k1};
  if (model == "RADIAL") return {f, cx, cy, k.k1, k.k2};
  if (model == "OPENCV") return {k.fx, k.fy, cx, cy, k.k1, k.k2, k.p1, k.p2};
  throw InputError("option 'reconstruct.camera_model': unsupported '" + model + "'");
}

std::string JoinParams(const std::vector<double>& params) {
  std::string text;
  for (double p : params) text += (text.empty() ? "" : ",") + FormatDouble(p);
  return text;
}

// What headfit knows about a photo's camera before SfM.
CameraIntrinsics PriorIntrinsics(const PhotoInfo& photo) {
  if (photo.intrinsics) return *photo.intrinsics;
  CameraIntrinsics k;
  k.width = photo.width;
  k.height = photo.height;
  k.fx = k.fy = photo.focal_px.value_or(0);
  // COLMAP's default principal point is the image centre (w/2 in its
  // convention, w/2 - 0.5 in ours).
  k.cx = photo.width / 2.0 - kColmapPixelOffset;
  k.cy = photo.height / 2.0 - kColmapPixelOffset;
  return k;
}

bool SameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && std::abs(a.fx - b.fx) < 1e-9 &&
         std::abs(a.fy - b.fy) < 1e-9 && std::abs(a.cx - b.cx) < 1e-9 &&
         std::abs(a.cy - b.cy) < 1e-9;
}

// Number of images in a binary COLMAP model (images.bin starts with it).
uint64_t NumImagesInBinaryModel(const std::filesystem::path& dir) {
  std::ifstream in(dir / "images.bin", std::ios::binary);
  uint64_t count = 0;
  if (!in.read(reinterpret_cast<char*>(&count), sizeof(count))) return 0;
  return count;
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string text;
  for (const auto& name : names) text += (text.empty() ? "" : ", ") + name;
  return text;
}

// Runs COLMAP's mapper with `args` into `output` and returns the folder of
// its model with the most registered photos (empty: none). COLMAP exits with
// an error when no initial pair is found; that is the "nothing registered"
// case, its message in *failure.
std::filesystem::path RunMapper(const std::filesystem::path& executable, ColmapArgs args,
                                const std::filesystem::path& output, int num_photos,
                                std::string* failure) {
  std::filesystem::create_directories(output);
  SetArg(&args, "output_path", output.string());
  failure->clear();
  try {
    RunColmap(executable, "mapper", args, "mapper", "Registering image #", num_photos);
  } catch (const StageError& error) {
    *failure = error.what();
  }
  std::filesystem::path best_dir;
  uint64_t best = 0;
  for (const auto& entry : std::filesystem::directory_iterator(output)) {
    if (!entry.is_directory()) continue;
    const uint64_t count = NumImagesInBinaryModel(entry.path());
    if (count > best) {
      best = count;
      best_dir = entry.path();
    }
  }
  return best_dir;
}

// COLMAP's feature extraction split over `num_chunks` processes of one
// thread each (its multi-threaded CPU SIFT is not repeatable), each on a
// contiguous part of `image_list` into a database of its own, merged in
// order into the database of `extract`: the same features, under the same
// image ids, as one process on one thread gives.
void ExtractInChunks(const std::filesystem::path& executable, const ColmapArgs& extract,
                     const std::filesystem::path& colmap_dir, const std::string& image_list,
                     int num_chunks) {
  std::vector<std::string> names;
  std::istringstream lines(image_list);
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty()) names.push_back(line);
  }
  std::string database;
  for (const auto& [key, value] : extract) {
    if (key == "database_path") database = value;
  }
  std::vector<std::filesystem::path> parts;
  std::vector<std::thread> workers;
  std::vector<std::exception_ptr> errors(num_chunks);
  for (int k = 0; k < num_chunks; ++k) {
    const size_t begin = names.size() * k / num_chunks, end = names.size() * (k + 1) / num_chunks;
    std::string list;
    for (size_t i = begin; i < end; ++i) list += names[i] + "\n";
    const std::filesystem::path list_path =
        colmap_dir / ("image_list_part" + std::to_string(k) + ".txt");
    WriteFileAtomic(list_path, list);
    const std::filesystem::path part =
        k == 0 ? std::filesystem::path(database)
               : colmap_dir / ("database_part" + std::to_string(k) + ".db");
    std::filesystem::remove(part);
    if (k > 0) parts.push_back(part);
    ColmapArgs args = extract;
    SetArg(&args, "database_path", part.string());
    SetArg(&args, "image_list_path", list_path.string());
    SetArg(&args, "SiftExtraction.num_threads", "1");
    workers.emplace_back([&, args, k] {
      try {
        RunColmap(executable, "feature_extractor", args, "features");
      } catch (...) {
        errors[k] = std::current_exception();
      }
    });
  }
  for (auto& worker : workers) worker.join();
  for (const auto& error : errors) {
    if (error) std::rethrow_exception(error);
  }
  MergeColmapDatabases(database, parts);
  for (const auto& part : parts) std::filesystem::remove(part);
}

// A COLMAP model and its registered photos in headfit's convention.
struct SparseModel {
  ColmapModel model;
  std::map<std::string, RegisteredCamera> registered;
  std::vector<std::string> unregistered;
};

// Converts the binary model in `model_dir` to text in `text_dir` (kept in
// the workspace beside it) and reads it.
SparseModel ReadSparseModel(const std::filesystem::path& executable,
                            const std::filesystem::path& model_dir,
                            const std::filesystem::path& text_dir, const ImageSet& images,
                            const std::map<std::string, std::string>& colmap_name_of) {
  std::filesystem::create_directories(text_dir);
  RunColmap(executable, "model_converter",
            {{"input_path", model_dir.string()},
             {"output_path", text_dir.string()},
             {"output_type", "TXT"}},
            "convert");
  SparseModel sparse;
  sparse.model = ReadColmapTextModel(text_dir);
  for (const auto& photo : images.images) {
    const ColmapImage* image = sparse.model.FindImage(colmap_name_of.at(photo.name));
    if (!image) {
      sparse.unregistered.push_back(photo.name);
      continue;
    }
    sparse.registered[photo.name] = {
        IntrinsicsFromColmap(sparse.model.cameras.at(image->camera_id)), image->CameraFromWorld()};
  }
  return sparse;
}

// The 68 landmarks triangulated from the registered views that found them.
struct LandmarkTriangulation {
  std::vector<std::string> view_names;  // TriangulatedPoint's view indices
  std::vector<TriangulatedPoint> points;

  std::optional<double> MedianErrorPx() const {
    std::vector<double> errors;
    for (const auto& p : points) {
      if (p.xyz) errors.push_back(p.rms_reprojection_error_px);
    }
    return MedianLandmarkTriangulationErrorPx(std::move(errors));
  }
};

LandmarkTriangulation TriangulateLandmarks(
    const std::map<std::string, RegisteredCamera>& registered,
    const std::map<std::string, ImageLandmarks>& landmarks, const TriangulationOptions& options) {
  LandmarkTriangulation result;
  std::vector<TriangulationView> views;
  for (const auto& [name, camera] : registered) {
    if (!landmarks.count(name)) continue;
    result.view_names.push_back(name);
    views.push_back({camera.intrinsics, camera.camera_from_world});
  }
  result.points.resize(kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) {
    std::vector<PointObservation> observations;
    for (size_t v = 0; v < views.size(); ++v) {
      const auto& point = landmarks.at(result.view_names[v]).points[k];
      if (point) observations.push_back({static_cast<int>(v), point->xy, point->confidence});
    }
    result.points[k] = TriangulateRobust(views, observations, options);
  }
  return result;
}

// Removes the points whose every observation is an added track's keypoint
// (index at or past first_added[image]); returns how many.
int DropAddedTrackPoints(const std::map<int, int>& first_added, ColmapModel* model) {
  int dropped = 0;
  for (auto it = model->points.begin(); it != model->points.end();) {
    const bool only_added =
        std::all_of(it->second.track.begin(), it->second.track.end(), [&](const auto& element) {
          const auto first = first_added.find(element.first);
          return first != first_added.end() && element.second >= first->second;
        });
    if (only_added) {
      it = model->points.erase(it);
      ++dropped;
    } else {
      ++it;
    }
  }
  return dropped;
}

}  // namespace

void ReconstructOptions::Check() const {
  Schema().CheckValues(*this);
  CheckOption(!colmap.empty(), "reconstruct.colmap", "must not be empty");
  CheckOption(num_threads == -1 || num_threads >= 1, "reconstruct.num_threads",
              "must be -1 (all cores) or >= 1");
  matching.Check();
  triangulation.Check();
  scale.Check();
  guided.Check();
}

const OptionSchema<ReconstructOptions>& ReconstructOptions::Schema() {
  using O = ReconstructOptions;
  static const OptionSchema<O> schema =
      OptionSchema<O>("reconstruct")
          .Text("colmap", &O::colmap, {}, "Path or name (looked up on PATH) of COLMAP.")
          .Text("preset", &O::preset, {"face-capture", "default"},
                "COLMAP settings that register close-up face photos, or COLMAP's own defaults.")
          .Text("camera_model", &O::camera_model,
                {"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV"},
                "COLMAP camera model.")
          .Text("single_camera", &O::single_camera, {"auto", "true", "false"},
                "One camera shared by all photos; auto: shared when every photo has the same "
                "size, EXIF camera and focal length, and the other choice once when not every "
                "photo registers.")
          .Flag("use_known_poses", &O::use_known_poses,
                "Known-rig mode when images.json gives every photo's intrinsics and pose.")
          .Text("matcher", &O::matcher, {"headfit", "colmap"},
                "Feature matching: exact nearest neighbours and OpenCV's RANSAC (the same "
                "photos give the same reconstruction), or COLMAP's exhaustive matcher (not "
                "repeatable run to run).")
          .Flag("use_masks", &O::use_masks, "Restrict features to a dilated hull of the landmarks.")
          .Number("mask_dilation", &O::mask_dilation, Range::Closed(0, 3),
                  "Mask growth beyond the landmark hull, fraction of the hull's size.")
          .Number("max_image_size", &O::max_image_size, Range::AtLeast(100),
                  "COLMAP SiftExtraction.max_image_size.")
          .Number("max_num_features", &O::max_num_features, Range::AtLeast(100),
                  "COLMAP SiftExtraction.max_num_features.")
          .Number("num_threads", &O::num_threads, Range::AtLeast(-1),
                  "Threads of COLMAP and the matcher (-1: all cores).")
          .Number("random_seed", &O::random_seed, Range::Any(),
                  "COLMAP --random_seed, for repeatable runs.")
          .Number("min_registered", &O::min_registered, Range::AtLeast(2),
                  "Fewer registered photos than this is an error.")
          .Number("two_view_tracks_max_photos", &O::two_view_tracks_max_photos, Range::AtLeast(0),
                  "With this many photos or fewer, points seen in only two are triangulated "
                  "too: a ring of 6 leaves the face with few points otherwise. 0 = never.")
          .Number("landmark_tracks_max_error_px", &O::landmark_tracks_max_error_px,
                  Range::AtLeast(0),
                  "When the first model's landmarks reproject within this median, they are "
                  "added to COLMAP's database as tracks and the mapper runs again: face skin "
                  "gives few SIFT matches between views far apart. 0 = off.")
          .Nested(&O::guided, GuidedLandmarksOptions::Schema())
          .TextList("feature_extractor_args", &O::feature_extractor_args,
                    "Extra COLMAP feature_extractor options \"Section.key=value\"; they "
                    "override the preset and the options above.")
          .TextList("matcher_args", &O::matcher_args, "... of the matcher.")
          .TextList("mapper_args", &O::mapper_args, "... of the mapper.")
          .Nested(&O::triangulation, TriangulationOptions::Schema())
          .Nested(&O::scale, ScaleOptions::Schema());
  return schema;
}

ReconstructOptions ReconstructOptions::FromConfig(const Config& config) {
  ReconstructOptions o;
  Schema().Read(config, &o);
  o.matching.num_threads = o.num_threads;
  o.detector = LandmarksOptions::FromConfig(config);
  o.Check();
  return o;
}

namespace {

// COLMAP's workspace for one run, and the two names of each photo.
struct ColmapWorkspace {
  std::filesystem::path executable;
  std::filesystem::path dir;  // out_dir/colmap
  std::filesystem::path database;
  std::filesystem::path image_root;
  std::string image_list;  // COLMAP names, one a line
  int num_photos = 0;
  std::vector<std::string> names;                      // headfit names, in images.json order
  std::map<std::string, std::string> colmap_name_of;   // headfit name -> COLMAP name
  std::map<std::string, std::string> headfit_name_of;  // COLMAP name -> headfit name
};

// A fresh COLMAP workspace each run: a stale database would mix old images.
ColmapWorkspace PrepareColmapWorkspace(const ImageSet& images,
                                       const std::filesystem::path& executable,
                                       const std::filesystem::path& out_dir) {
  ColmapWorkspace ws;
  ws.executable = executable;
  ws.num_photos = static_cast<int>(images.images.size());
  ws.dir = out_dir / "colmap";
  std::filesystem::remove_all(ws.dir);
  std::filesystem::create_directories(ws.dir);
  ws.database = ws.dir / "database.db";
  ws.image_root = images.image_dir;
  for (const auto& photo : images.images) ws.names.push_back(photo.name);
  for (const auto& photo : images.images) {
    const auto relative = photo.path.lexically_relative(ws.image_root);
    if (relative.empty() || *relative.begin() == "..") {
      throw InputError(photo.path.string() + ": not inside the photo folder " +
                       ws.image_root.string());
    }
    ws.colmap_name_of[photo.name] = relative.generic_string();
    ws.headfit_name_of[relative.generic_string()] = photo.name;
    ws.image_list += relative.generic_string() + "\n";
  }
  WriteFileAtomic(ws.dir / "image_list.txt", ws.image_list);
  return ws;
}

// Face masks: COLMAP reads <mask_path>/<image name>.png.
void WriteFaceMasks(const ImageSet& images, const std::map<std::string, ImageLandmarks>& landmarks,
                    const ReconstructOptions& options, ColmapWorkspace& ws) {
  std::vector<std::string> unmasked;
  for (const auto& photo : images.images) {
    const auto it = landmarks.find(photo.name);
    cv::Mat mask;
    if (it != landmarks.end() && it->second.NumFound() >= 3) {
      mask = FaceMask(it->second, photo.width, photo.height, options.mask_dilation);
    } else {
      // Without landmarks the whole photo is used rather than none of it.
      mask = cv::Mat(photo.height, photo.width, CV_8UC1, cv::Scalar(255));
      unmasked.push_back(photo.name);
    }
    const auto path = ws.dir / "masks" / (ws.colmap_name_of[photo.name] + ".png");
    std::filesystem::create_directories(path.parent_path());
    WriteImageAtomic(path, mask);
  }
  if (!unmasked.empty()) {
    LogWarning("no landmarks, so no face mask, for: " + JoinNames(unmasked));
  }
}

// How COLMAP is told about the cameras.
struct CameraSetup {
  std::vector<CameraIntrinsics> priors;  // per photo, fx = 0 where unknown
  bool all_focal_known = true;
  bool all_intrinsics_known = true;
  bool shared_prior = false;  // every photo has the same known intrinsics
  std::string camera_model;
  bool single_camera = false;
  Json camera_sharing;  // the choice and its reason, for cameras.json
  // Per-photo known intrinsics, written into the database after extraction.
  bool update_database_cameras = false;
};

// Camera priors: one shared known camera, per-photo known cameras, or none.
CameraSetup ChooseCameras(const ImageSet& images, const ReconstructOptions& options,
                          bool known_rig) {
  CameraSetup setup;
  for (const auto& photo : images.images) {
    setup.priors.push_back(PriorIntrinsics(photo));
    setup.all_focal_known = setup.all_focal_known && setup.priors.back().fx > 0;
    setup.all_intrinsics_known = setup.all_intrinsics_known && photo.intrinsics.has_value();
  }
  setup.shared_prior = setup.all_focal_known;
  for (const auto& k : setup.priors) {
    setup.shared_prior = setup.shared_prior && SameIntrinsics(k, setup.priors[0]);
  }
  setup.camera_model = known_rig ? "PINHOLE" : options.camera_model;
  // One shared camera or one per photo: a rig of several cameras, or
  // photos of different sizes, in one shared camera register 2 of 6.
  setup.single_camera = options.single_camera == "true";
  setup.camera_sharing = {{"option", options.single_camera}};
  if (options.single_camera == "auto") {
    const CameraSharing sharing = PhotosShareOneCamera(images);
    setup.single_camera = sharing.shared;
    setup.camera_sharing["reason"] = sharing.reason;
  } else {
    setup.camera_sharing["reason"] = "reconstruct.single_camera is " + options.single_camera;
  }
  LogInfo(std::string("reconstruct: ") +
          (setup.single_camera ? "one shared camera" : "one camera per photo") + " (" +
          setup.camera_sharing["reason"].get<std::string>() + ")");
  setup.update_database_cameras =
      setup.all_focal_known && !(setup.shared_prior && setup.single_camera);
  return setup;
}

// SIFT features of every photo into the database (in parallel parts with
// headfit's matcher), with the known cameras; returns the database's images
// and records each photo's keypoint count in `keypoints`.
std::vector<ColmapDatabaseImage> ExtractFeatures(const ImageSet& images,
                                                 const ReconstructOptions& options,
                                                 const CameraSetup& cameras,
                                                 const ColmapWorkspace& ws, Json* keypoints) {
  const int n = ws.num_photos;
  const std::string seed = std::to_string(options.random_seed);
  const std::string threads = std::to_string(options.num_threads);
  ColmapArgs extract = {
      {"random_seed", seed},
      {"database_path", ws.database.string()},
      {"image_path", ws.image_root.string()},
      {"image_list_path", (ws.dir / "image_list.txt").string()},
      {"ImageReader.camera_model", cameras.camera_model},
      {"SiftExtraction.use_gpu", "0"},
      {"SiftExtraction.num_threads", threads},
      {"SiftExtraction.max_image_size", std::to_string(options.max_image_size)},
      {"SiftExtraction.max_num_features", std::to_string(options.max_num_features)}};
  if (cameras.shared_prior && cameras.single_camera) {
    SetArg(&extract, "ImageReader.single_camera", "1");
    SetArg(&extract, "ImageReader.camera_params",
           JoinParams(ColmapParams(cameras.camera_model, cameras.priors[0])));
  } else if (cameras.update_database_cameras) {
    SetArg(&extract, "ImageReader.single_camera_per_image", "1");
  } else {
    SetArg(&extract, "ImageReader.single_camera", cameras.single_camera ? "1" : "0");
  }
  if (options.use_masks) SetArg(&extract, "ImageReader.mask_path", (ws.dir / "masks").string());
  if (options.preset == "face-capture") {
    // Skin has little texture: keep weaker extrema and describe them robustly
    // under the strong perspective change of close-up views.
    SetArg(&extract, "SiftExtraction.estimate_affine_shape", "1");
    SetArg(&extract, "SiftExtraction.domain_size_pooling", "1");
    SetArg(&extract, "SiftExtraction.peak_threshold", "0.004");
  }
  ApplyUserArgs(&extract, options.feature_extractor_args, "reconstruct.feature_extractor_args");
  LogInfo("reconstruct: extracting features (" + std::to_string(n) + " photos)");
  const int num_chunks =
      options.matcher == "headfit"
          ? std::min(n, options.num_threads > 0
                            ? options.num_threads
                            : std::max(1, static_cast<int>(std::thread::hardware_concurrency())))
          : 1;
  if (num_chunks <= 1) {
    RunColmap(ws.executable, "feature_extractor", extract, "features", "Processed file \\[", n);
  } else {
    ExtractInChunks(ws.executable, extract, ws.dir, ws.image_list, num_chunks);
    // Each part made its own shared camera.
    if (cameras.single_camera) SetColmapCameraSharing(ws.database, /*shared=*/true);
  }

  const auto database_images = ReadColmapDatabaseImages(ws.database);
  if (cameras.update_database_cameras) {
    // Per-photo known intrinsics: COLMAP's command line takes only one set.
    for (const auto& db_image : database_images) {
      const auto name = ws.headfit_name_of.at(db_image.name);
      const int index =
          static_cast<int>(std::find_if(images.images.begin(), images.images.end(),
                                        [&](const PhotoInfo& p) { return p.name == name; }) -
                           images.images.begin());
      ColmapCamera camera;
      camera.camera_id = db_image.camera_id;
      camera.model = cameras.camera_model;
      camera.width = cameras.priors[index].width;
      camera.height = cameras.priors[index].height;
      camera.params = ColmapParams(cameras.camera_model, cameras.priors[index]);
      WriteColmapDatabaseCamera(ws.database, camera);
    }
  }
  *keypoints = Json::object();
  std::vector<std::string> featureless;
  for (const auto& [name, count] : ReadColmapKeypointCounts(ws.database)) {
    (*keypoints)[name] = count;
    if (count < 50) featureless.push_back(name);
  }
  if (!featureless.empty()) {
    LogWarning("few SIFT features (< 50) in: " + JoinNames(featureless) +
               " (blurred, dark or textureless photos, or masks too tight: "
               "reconstruct.mask_dilation)");
  }
  return database_images;
}

// Feature matches into the database: headfit's repeatable matcher (its
// summary returned) or COLMAP's exhaustive one (null returned).
Json MatchFeatures(const ReconstructOptions& options, const ColmapWorkspace& ws) {
  Json matching_summary;
  if (options.matcher == "headfit") {
    LogInfo("reconstruct: matching features (headfit's repeatable matcher)");
    matching_summary = MatchColmapDatabase(ws.database, options.matching);
  } else {
    ColmapArgs match = {{"random_seed", std::to_string(options.random_seed)},
                        {"database_path", ws.database.string()},
                        {"SiftMatching.use_gpu", "0"},
                        {"SiftMatching.num_threads", std::to_string(options.num_threads)}};
    if (options.preset == "face-capture") SetArg(&match, "SiftMatching.guided_matching", "1");
    ApplyUserArgs(&match, options.matcher_args, "reconstruct.matcher_args");
    LogInfo("reconstruct: matching features");
    const int blocks = (ws.num_photos + 49) / 50;
    RunColmap(ws.executable, "exhaustive_matcher", match, "matching", "Matching block \\[",
              blocks * blocks);
  }
  return matching_summary;
}

// The mapper's (and point triangulator's) arguments both modes share.
ColmapArgs BaseMapperArgs(const ReconstructOptions& options, const CameraSetup& cameras,
                          bool known_rig, const ColmapWorkspace& ws) {
  ColmapArgs map = {{"random_seed", std::to_string(options.random_seed)},
                    {"database_path", ws.database.string()},
                    {"image_path", ws.image_root.string()},
                    {"Mapper.num_threads", std::to_string(options.num_threads)}};
  if (cameras.all_intrinsics_known || known_rig) {
    // Calibrated cameras: keep their intrinsics fixed.
    SetArg(&map, "Mapper.ba_refine_focal_length", "0");
    SetArg(&map, "Mapper.ba_refine_principal_point", "0");
    SetArg(&map, "Mapper.ba_refine_extra_params", "0");
  }
  if (ws.num_photos <= options.two_view_tracks_max_photos) {
    SetArg(&map, "Mapper.tri_ignore_two_view_tracks", "0");
  }
  return map;
}

// Known-rig mode: the given poses, COLMAP only triangulates the points.
SparseModel TriangulateWithKnownPoses(const ImageSet& images,
                                      const std::vector<ColmapDatabaseImage>& database_images,
                                      const ReconstructOptions& options, ColmapArgs map,
                                      const ColmapWorkspace& ws, std::filesystem::path* model_dir) {
  ColmapModel rig;
  for (const auto& db_image : database_images) {
    const PhotoInfo* photo = images.Find(ws.headfit_name_of.at(db_image.name));
    rig.cameras[db_image.camera_id] = PinholeToColmap(db_image.camera_id, *photo->intrinsics);
    WriteColmapDatabaseCamera(ws.database, rig.cameras[db_image.camera_id]);
    ColmapImage image;
    image.image_id = db_image.image_id;
    image.camera_id = db_image.camera_id;
    image.name = db_image.name;
    image.SetCameraFromWorld(*photo->camera_from_world);
    rig.images[image.image_id] = image;
  }
  WriteColmapTextModel(ws.dir / "known_poses", rig);
  *model_dir = ws.dir / "sparse" / "0";
  std::filesystem::create_directories(*model_dir);
  SetArg(&map, "input_path", (ws.dir / "known_poses").string());
  SetArg(&map, "output_path", model_dir->string());
  map.erase(std::remove_if(map.begin(), map.end(),
                           [](const auto& kv) { return kv.first == "Mapper.num_threads"; }),
            map.end());
  ApplyUserArgs(&map, options.mapper_args, "reconstruct.mapper_args");
  LogInfo("reconstruct: triangulating with the known poses (known-rig mode)");
  RunColmap(ws.executable, "point_triangulator", map, "triangulation", "Triangulating image #",
            ws.num_photos);
  return ReadSparseModel(ws.executable, *model_dir, ws.dir / "text", images, ws.colmap_name_of);
}

// The SfM mapper's arguments: the shared ones, the face-capture preset's and
// the user's.
ColmapArgs SfmMapperArgs(ColmapArgs map, const ReconstructOptions& options) {
  if (options.preset == "face-capture") {
    // Few, close views of a small object: accept weaker initial pairs and
    // registrations than COLMAP's defaults (tuned for scenes). The initial
    // triangulation angle stays at COLMAP's 16 degrees: from a pair 10
    // degrees apart a rounded object's relative pose is ambiguous, and
    // COLMAP halves the angle itself when no pair qualifies.
    SetArg(&map, "Mapper.init_min_num_inliers", "50");
    SetArg(&map, "Mapper.init_max_error", "4");
    SetArg(&map, "Mapper.abs_pose_min_num_inliers", "15");
    SetArg(&map, "Mapper.abs_pose_min_inlier_ratio", "0.15");
    SetArg(&map, "Mapper.abs_pose_max_error", "12");
    SetArg(&map, "Mapper.min_num_matches", "10");
    SetArg(&map, "Mapper.multiple_models", "0");
  }
  ApplyUserArgs(&map, options.mapper_args, "reconstruct.mapper_args");
  return map;
}

// Structure from motion by COLMAP's mapper; with single_camera "auto" and
// photos left unregistered, once more with the other camera sharing, kept
// when it registers more (recorded in cameras->camera_sharing).
SparseModel RunStructureFromMotion(const ImageSet& images, const ReconstructOptions& options,
                                   const ColmapArgs& map, const ColmapWorkspace& ws,
                                   CameraSetup* cameras, std::filesystem::path* model_dir) {
  const int n = ws.num_photos;
  bool& single_camera = cameras->single_camera;
  Json& camera_sharing = cameras->camera_sharing;
  LogInfo("reconstruct: structure from motion (COLMAP mapper)");
  std::string mapper_failure;
  *model_dir = RunMapper(ws.executable, map, ws.dir / "sparse", n, &mapper_failure);
  std::optional<SparseModel> first;
  if (!model_dir->empty()) {
    first = ReadSparseModel(ws.executable, *model_dir, ws.dir / "text", images, ws.colmap_name_of);
  }
  const int first_registered = first ? static_cast<int>(first->registered.size()) : 0;
  if (options.single_camera == "auto" && first_registered < n) {
    // The other choice once, on the same features and matches.
    Json retry = {
        {"single_camera", !single_camera}, {"first_registered", first_registered}, {"used", false}};
    if (!SetColmapCameraSharing(ws.database, !single_camera)) {
      retry["skipped"] = "photos of different sizes cannot share one camera";
    } else {
      LogInfo("reconstruct: " + std::to_string(first_registered) + "/" + std::to_string(n) +
              " photos registered with " +
              (single_camera ? "one shared camera" : "one camera per photo") +
              "; the mapper again with " +
              (single_camera ? "one camera per photo" : "one shared camera"));
      std::string failure;
      const std::filesystem::path other_dir =
          RunMapper(ws.executable, map, ws.dir / "sparse_other_cameras", n, &failure);
      std::optional<SparseModel> other;
      if (!other_dir.empty()) {
        other = ReadSparseModel(ws.executable, other_dir, ws.dir / "text_other_cameras", images,
                                ws.colmap_name_of);
      }
      const int other_registered = other ? static_cast<int>(other->registered.size()) : 0;
      retry["registered"] = other_registered;
      if (other_registered > first_registered) {
        first = std::move(other);
        *model_dir = other_dir;
        mapper_failure = failure;
        single_camera = !single_camera;
        retry["used"] = true;
        camera_sharing["reason"] = camera_sharing["reason"].get<std::string>() +
                                   "; the other choice registered more photos (" +
                                   std::to_string(other_registered) + " against " +
                                   std::to_string(first_registered) + ")";
      } else {
        SetColmapCameraSharing(ws.database, single_camera);  // as the kept model saw it
      }
    }
    camera_sharing["retry"] = retry;
  }
  if (!first) {
    throw StageError("COLMAP registered no photos of " + JoinNames(ws.names) +
                     ": no initial pair could be matched. Try more photos with more overlap (15-30 "
                     "degrees apart), reconstruct.preset face-capture, a known focal length "
                     "(intrinsics.json), or reconstruct.use_masks false" +
                     (mapper_failure.empty() ? std::string() : " (" + mapper_failure + ")"));
  }
  if (!mapper_failure.empty()) LogWarning(mapper_failure);
  return std::move(*first);
}

void RequireEnoughRegistered(const SparseModel& sparse, const ReconstructOptions& options,
                             const ColmapWorkspace& ws) {
  const int n = ws.num_photos;
  LogInfo("reconstruct: " + std::to_string(sparse.registered.size()) + "/" + std::to_string(n) +
          " photos registered, " + std::to_string(sparse.model.points.size()) + " points, mean " +
          "reprojection error " + FormatDouble(sparse.model.MeanReprojectionError()) + " px");
  if (static_cast<int>(sparse.registered.size()) < options.min_registered) {
    throw StageError("only " + std::to_string(sparse.registered.size()) + " of " +
                     std::to_string(n) + " photos registered (reconstruct.min_registered = " +
                     std::to_string(options.min_registered) +
                     "); not registered: " + JoinNames(sparse.unregistered) +
                     ". Try reconstruct.preset face-capture, more photos with more overlap, "
                     "a known focal length (intrinsics.json), or check the face masks in " +
                     (ws.dir / "masks").string());
  }
}

// Guidance by the geometry: views' landmarks detected again near the
// triangulated points, or dropped where the geometry does not support them;
// the landmarks triangulated again when any changed. Returns the record.
Json GuideLandmarksByGeometry(const ImageSet& images, const SparseModel& sparse,
                              const ReconstructOptions& options,
                              const std::filesystem::path& out_dir,
                              std::map<std::string, ImageLandmarks>* landmarks,
                              LandmarkTriangulation* triangulation) {
  Json guidance = {{"used", false}};
  if (!options.guided.enabled) {
    guidance["skipped"] = "reconstruct.guided_landmarks is false";
    return guidance;
  }
  const auto step_start = Clock::now();
  std::vector<GuidedView> guided_views;
  for (const auto& [name, camera] : sparse.registered) {
    guided_views.push_back({name, camera.intrinsics, camera.camera_from_world});
  }
  std::vector<std::optional<Eigen::Vector3d>> xyz(kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) xyz[k] = triangulation->points[k].xyz;
  const std::vector<GuidedViewReport> reports =
      GuideLandmarks(images, guided_views, xyz, options.detector, options.guided, landmarks,
                     out_dir / "guided_overlays");
  if (reports.empty()) {
    guidance["skipped"] = "no detected landmarks (annotations or truth are used as given)";
    return guidance;
  }
  int redetected = 0, dropped = 0, hidden = 0, unsupported = 0;
  for (const auto& r : reports) {
    redetected += r.action == "redetected";
    dropped += r.action == "dropped";
    hidden += r.hidden_dropped;
    unsupported += r.unsupported_dropped;
  }
  LogInfo("reconstruct: landmarks guided by the geometry: " + std::to_string(redetected) +
          " views detected again, " + std::to_string(dropped) + " without support, " +
          std::to_string(hidden) + " hidden jaw points and " + std::to_string(unsupported) +
          " unsupported points left out");
  *triangulation = TriangulateLandmarks(sparse.registered, *landmarks, options.triangulation);
  return {{"used", true},
          {"views_redetected", redetected},
          {"views_dropped", dropped},
          {"hidden_jaw_points_dropped", hidden},
          {"unsupported_points_dropped", unsupported},
          {"views", GuidedReportsToJson(reports)},
          {"seconds", SecondsSince(step_start)}};
}

// Landmark tracks: the mapper again, with the landmarks among its matches,
// when they agree with the first model; its model replaces the first when it
// registers as many photos. Returns the record.
Json AddLandmarkTracks(const ImageSet& images,
                       const std::vector<ColmapDatabaseImage>& database_images,
                       const std::map<std::string, ImageLandmarks>& landmarks,
                       const ReconstructOptions& options, bool known_rig, const ColmapArgs& map,
                       const ColmapWorkspace& ws, SparseModel* sparse,
                       std::filesystem::path* model_dir, LandmarkTriangulation* triangulation) {
  const int n = ws.num_photos;
  Json landmark_tracks = {{"used", false}};
  if (known_rig) {
    landmark_tracks["skipped"] = "known-rig mode: the poses are given";
    return landmark_tracks;
  }
  if (options.landmark_tracks_max_error_px <= 0.0) {
    landmark_tracks["skipped"] = "reconstruct.landmark_tracks_max_error_px is 0";
    return landmark_tracks;
  }
  const std::optional<double> median = triangulation->MedianErrorPx();
  landmark_tracks["median_error_px"] = median ? Json(*median) : Json();
  landmark_tracks["max_error_px"] = options.landmark_tracks_max_error_px;
  if (!median || *median > options.landmark_tracks_max_error_px) {
    landmark_tracks["skipped"] = "median landmark reprojection error above the threshold";
    return landmark_tracks;
  }
  const auto step_start = Clock::now();
  std::map<std::string, int> image_id_of;
  for (const auto& db_image : database_images) {
    image_id_of[ws.headfit_name_of.at(db_image.name)] = db_image.image_id;
  }
  std::map<int, std::vector<std::optional<Eigen::Vector2d>>> points_by_image;
  int num_tracks = 0;
  for (int k = 0; k < kNumLandmarks; ++k) {
    const TriangulatedPoint& t = triangulation->points[k];
    if (!t.xyz || t.rms_reprojection_error_px > 2.0 * options.landmark_tracks_max_error_px) {
      continue;
    }
    ++num_tracks;
    for (int v : t.inlier_views) {
      const std::string& name = triangulation->view_names[v];
      auto& points = points_by_image[image_id_of.at(name)];
      points.resize(kNumLandmarks);
      // COLMAP's pixel convention puts the top-left corner at 0.
      points[k] = landmarks.at(name).points[k]->xy + Eigen::Vector2d(0.5, 0.5);
    }
  }
  LogInfo("reconstruct: structure from motion again with " + std::to_string(num_tracks) +
          " landmark tracks (median landmark error " + FormatDouble(*median) + " px)");
  std::map<int, int> first_added;
  std::string failure;
  std::filesystem::path second_dir;
  std::optional<SparseModel> second;
  // An extra: whatever goes wrong here leaves the first model in place.
  try {
    first_added = AppendColmapTracks(ws.database, points_by_image);
    second_dir = RunMapper(ws.executable, map, ws.dir / "sparse_landmarks", n, &failure);
    if (!second_dir.empty()) {
      second = ReadSparseModel(ws.executable, second_dir, ws.dir / "text_landmarks", images,
                               ws.colmap_name_of);
    }
  } catch (const std::runtime_error& error) {  // StageError, InputError
    failure = error.what();
    second.reset();
  }
  landmark_tracks["tracks"] = num_tracks;
  landmark_tracks["seconds"] = SecondsSince(step_start);
  if (second && second->registered.size() >= sparse->registered.size()) {
    // The landmarks' own points are calibrate's 3D landmarks already.
    const int dropped = DropAddedTrackPoints(first_added, &second->model);
    LogInfo("reconstruct: " + std::to_string(second->registered.size()) + "/" + std::to_string(n) +
            " photos registered, " + std::to_string(second->model.points.size()) + " points (" +
            std::to_string(dropped) + " landmark-only points left out), mean reprojection " +
            "error " + FormatDouble(second->model.MeanReprojectionError()) + " px");
    *sparse = std::move(*second);
    *model_dir = second_dir;
    *triangulation = TriangulateLandmarks(sparse->registered, landmarks, options.triangulation);
    landmark_tracks["used"] = true;
    landmark_tracks["landmark_only_points_dropped"] = dropped;
  } else {
    const std::string why = second ? "it registered " + std::to_string(second->registered.size()) +
                                         " photos, " + "the first model " +
                                         std::to_string(sparse->registered.size())
                            : failure.empty() ? std::string("it made no model")
                                              : "it failed (" + failure + ")";
    LogWarning("reconstruct: the mapper with landmark tracks is not used: " + why);
    landmark_tracks["skipped"] = why;
  }
  return landmark_tracks;
}

// Metric scale (ArUco markers, a known rig or the landmarks' typical size),
// applied to everything reconstruct writes.
ScaleResult MetricScale(const ImageSet& images,
                        const std::map<std::string, RegisteredCamera>& registered,
                        const ReconstructOptions& options, bool known_rig,
                        const std::vector<std::optional<Eigen::Vector3d>>& landmark_xyz) {
  ScaleResult scale;
  if (options.scale.method == "marker") {
    std::vector<TriangulationView> marker_views;
    std::vector<MarkerObservation> markers;
    for (const auto& [name, camera] : registered) {
      const PhotoInfo* photo = images.Find(name);
      const cv::Mat image = ReadGrayImage(photo->path);
      const auto found = DetectArucoMarkers(image, static_cast<int>(marker_views.size()),
                                            options.scale.marker_dictionary);
      markers.insert(markers.end(), found.begin(), found.end());
      marker_views.push_back({camera.intrinsics, camera.camera_from_world});
    }
    scale = MarkerScale(options.scale, marker_views, markers, options.triangulation);
  } else {
    scale = EstimateScale(options.scale, known_rig, landmark_xyz);
  }
  LogInfo("reconstruct: scale '" + scale.method + "' = " + FormatDouble(scale.scale) +
          (scale.metric ? " (world in mm)" : " (arbitrary units)"));
  return scale;
}

// cameras.json: every photo's camera in the scaled world, and the records.
void WriteCameras(const ImageSet& images, const SparseModel& sparse, const ScaleResult& scale,
                  bool known_rig, const Json& landmark_tracks, const Json& camera_sharing,
                  const std::filesystem::path& model_dir, const ColmapWorkspace& ws,
                  const std::filesystem::path& out_dir) {
  const ColmapModel& model = sparse.model;
  const double s = scale.scale;
  CamerasFile cameras_file;
  cameras_file.mode = known_rig ? "known-rig" : "sfm";
  for (const auto& photo : images.images) {
    CameraEntry& entry = cameras_file.images[photo.name];
    const auto it = sparse.registered.find(photo.name);
    if (it == sparse.registered.end()) continue;  // registered = false
    const CameraIntrinsics& k = it->second.intrinsics;
    const Eigen::Matrix4d camera_from_world = ScaleCameraFromWorld(it->second.camera_from_world, s);
    const ColmapImage* image = model.FindImage(ws.colmap_name_of.at(photo.name));
    const ColmapCamera& camera = model.cameras.at(image->camera_id);
    entry.registered = true;
    entry.width = k.width;
    entry.height = k.height;
    entry.fx = k.fx;
    entry.fy = k.fy;
    entry.cx = k.cx;
    entry.cy = k.cy;
    entry.k1 = k.k1;
    entry.k2 = k.k2;
    entry.p1 = k.p1;
    entry.p2 = k.p2;
    entry.camera_from_world = camera_from_world;
    entry.centre = RigidInverse(camera_from_world).topRightCorner<3, 1>();
    entry.colmap_camera_model = camera.model;
    entry.colmap_camera_id = camera.camera_id;
    entry.num_observations = static_cast<int>(image->observations.size());
  }
  cameras_file.num_images = ws.num_photos;
  cameras_file.num_registered = static_cast<int>(sparse.registered.size());
  cameras_file.unregistered = sparse.unregistered;
  cameras_file.num_points = static_cast<int>(model.points.size());
  cameras_file.mean_reprojection_error = model.MeanReprojectionError();
  cameras_file.landmark_tracks = landmark_tracks;
  cameras_file.camera_sharing = camera_sharing;
  cameras_file.scale = scale.ToJson();
  cameras_file.colmap_model = model_dir.string();
  WriteCamerasFile(out_dir / "cameras.json", cameras_file);
}

// points.ply: COLMAP's points, scaled, with colour, error and track length.
void WritePointCloud(const ColmapModel& model, double s, const std::filesystem::path& out_dir) {
  Mesh cloud;
  cloud.vertices.resize(static_cast<int>(model.points.size()), 3);
  cloud.faces.resize(0, 3);
  VertexAttributes attributes;
  attributes.colors.resize(cloud.vertices.rows(), 3);
  Eigen::VectorXd errors(cloud.vertices.rows()), track_lengths(cloud.vertices.rows());
  int row = 0;
  for (const auto& [id, point] : model.points) {
    cloud.vertices.row(row) = s * point.xyz.transpose();
    attributes.colors.row(row) = point.rgb.transpose();
    errors[row] = point.error;
    track_lengths[row] = static_cast<double>(point.track.size());
    ++row;
  }
  attributes.scalars = {{"reprojection_error", errors}, {"track_length", track_lengths}};
  WritePlyWithAttributes(out_dir / "points.ply", cloud, attributes);
}

// landmarks3d.json (scaled) and the 2D landmarks as used (after guidance),
// landmarks.json, for calibrate.
void WriteLandmarkFiles(const ImageSet& images,
                        const std::map<std::string, ImageLandmarks>& landmarks,
                        const LandmarkTriangulation& triangulation, const ScaleResult& scale,
                        int num_landmarks3d, const std::optional<double>& detected_median_error,
                        bool guided, const std::filesystem::path& out_dir) {
  const double s = scale.scale;
  Landmarks3dFile landmarks3d;
  landmarks3d.units = scale.metric ? "mm" : "arbitrary";
  landmarks3d.num_triangulated = num_landmarks3d;
  landmarks3d.median_error_px_as_detected = detected_median_error;
  for (int k = 0; k < kNumLandmarks; ++k) {
    const auto& t = triangulation.points[k];
    Landmark3dEntry entry;
    entry.ibug = k + 1;
    entry.num_views = t.xyz ? static_cast<int>(t.inlier_views.size()) : 0;
    for (int v : t.inlier_views) entry.views.push_back(triangulation.view_names[v]);
    for (int v : t.outlier_views) entry.rejected_views.push_back(triangulation.view_names[v]);
    if (t.xyz) {
      entry.xyz = Eigen::Vector3d(s * *t.xyz);
      entry.reprojection_error_px = t.rms_reprojection_error_px;
    } else {
      entry.failure = t.failure;
    }
    landmarks3d.landmarks.push_back(entry);
  }
  ImageLandmarksFile landmarks2d;
  landmarks2d.guided_by_geometry = guided;
  for (const auto& photo : images.images) {
    const auto it = landmarks.find(photo.name);
    if (it == landmarks.end()) continue;
    ImageLandmarksEntry& entry = landmarks2d.images[photo.name];
    entry = {it->second, photo.width, photo.height};
    entry.landmarks.silhouette.clear();  // a path relative to the landmarks stage's folder
  }
  WriteImageLandmarksFile(out_dir / "landmarks.json", landmarks2d);
  WriteLandmarks3dFile(out_dir / "landmarks3d.json", landmarks3d);
}

}  // namespace

nlohmann::json Reconstruct(const ImageSet& images,
                           const std::map<std::string, ImageLandmarks>& detected_landmarks,
                           const ReconstructOptions& options,
                           const std::filesystem::path& out_dir) {
  // Guidance by the geometry (below) replaces some views' landmarks.
  std::map<std::string, ImageLandmarks> landmarks = detected_landmarks;
  const auto start = Clock::now();
  Json timings = Json::object();
  const std::filesystem::path executable = FindColmapExecutable(options.colmap);
  const int n = static_cast<int>(images.images.size());
  if (n < options.min_registered) {
    throw InputError("reconstruct needs at least reconstruct.min_registered = " +
                     std::to_string(options.min_registered) + " photos, got " + std::to_string(n));
  }
  CheckViewpointsDiffer(images, landmarks);
  const bool known_rig = options.use_known_poses && images.AllPosesKnown();

  ColmapWorkspace ws = PrepareColmapWorkspace(images, executable, out_dir);
  if (options.use_masks) WriteFaceMasks(images, landmarks, options, ws);
  CameraSetup cameras = ChooseCameras(images, options, known_rig);

  auto step_start = Clock::now();
  Json keypoints;
  const std::vector<ColmapDatabaseImage> database_images =
      ExtractFeatures(images, options, cameras, ws, &keypoints);
  timings["feature_extractor_s"] = SecondsSince(step_start);
  step_start = Clock::now();
  const Json matching_summary = MatchFeatures(options, ws);
  timings["matcher_s"] = SecondsSince(step_start);

  std::filesystem::create_directories(ws.dir / "sparse");
  std::filesystem::path model_dir;
  step_start = Clock::now();
  const ColmapArgs base_map = BaseMapperArgs(options, cameras, known_rig, ws);
  // The SfM mapper's arguments, which the landmark tracks' second run reuses.
  ColmapArgs map = base_map;
  SparseModel sparse;
  if (known_rig) {
    sparse = TriangulateWithKnownPoses(images, database_images, options, base_map, ws, &model_dir);
  } else {
    map = SfmMapperArgs(base_map, options);
    sparse = RunStructureFromMotion(images, options, map, ws, &cameras, &model_dir);
  }
  cameras.camera_sharing["single_camera"] = cameras.single_camera;
  timings[known_rig ? "point_triangulator_s" : "mapper_s"] = SecondsSince(step_start);
  RequireEnoughRegistered(sparse, options, ws);

  LandmarkTriangulation triangulation =
      TriangulateLandmarks(sparse.registered, landmarks, options.triangulation);
  // The detector's noise as found, before guidance selects the points that
  // agree with the geometry (the fit's landmark weights use it).
  const std::optional<double> detected_median_error = triangulation.MedianErrorPx();
  const Json guidance =
      GuideLandmarksByGeometry(images, sparse, options, out_dir, &landmarks, &triangulation);
  timings["guided_landmarks_s"] = guidance.value("seconds", 0.0);
  const Json landmark_tracks =
      AddLandmarkTracks(images, database_images, landmarks, options, known_rig, map, ws, &sparse,
                        &model_dir, &triangulation);
  timings["landmark_tracks_s"] = landmark_tracks.value("seconds", 0.0);

  const int num_registered = static_cast<int>(sparse.registered.size());
  if (!sparse.unregistered.empty()) LogWarning("not registered: " + JoinNames(sparse.unregistered));
  std::vector<std::optional<Eigen::Vector3d>> landmark_xyz(kNumLandmarks);
  for (int k = 0; k < kNumLandmarks; ++k) landmark_xyz[k] = triangulation.points[k].xyz;
  const int num_landmarks3d = static_cast<int>(
      std::count_if(landmark_xyz.begin(), landmark_xyz.end(), [](const auto& p) { return p; }));
  if (num_landmarks3d == 0) {
    LogWarning(
        "no landmark could be triangulated (each needs two registered views that found "
        "it); the calibrate stage will lack 3D landmarks");
  }

  const ScaleResult scale =
      MetricScale(images, sparse.registered, options, known_rig, landmark_xyz);
  WriteCameras(images, sparse, scale, known_rig, landmark_tracks, cameras.camera_sharing, model_dir,
               ws, out_dir);
  WritePointCloud(sparse.model, scale.scale, out_dir);
  WriteLandmarkFiles(images, landmarks, triangulation, scale, num_landmarks3d,
                     detected_median_error, guidance["used"].get<bool>(), out_dir);

  timings["total_s"] = SecondsSince(start);
  return Json{{"mode", known_rig ? "known-rig" : "sfm"},
              {"preset", options.preset},
              {"num_images", n},
              {"two_view_tracks", n <= options.two_view_tracks_max_photos},
              {"num_registered", num_registered},
              {"unregistered", sparse.unregistered},
              {"num_points", sparse.model.points.size()},
              {"mean_reprojection_error_px", sparse.model.MeanReprojectionError()},
              {"num_landmarks3d", num_landmarks3d},
              {"landmark_tracks", landmark_tracks},
              {"guided_landmarks", guidance},
              {"camera_sharing", cameras.camera_sharing},
              {"matcher", options.matcher},
              {"matching", matching_summary},
              {"keypoints", keypoints},
              {"scale", scale.ToJson()},
              {"timings", timings}};
}

std::map<std::string, RegisteredCamera> RegisteredCameras(const CamerasFile& file) {
  std::map<std::string, RegisteredCamera> cameras;
  for (const auto& [name, entry] : file.images) {
    if (!entry.registered) continue;
    RegisteredCamera camera;
    CameraIntrinsics& k = camera.intrinsics;
    k.width = entry.width;
    k.height = entry.height;
    k.fx = entry.fx;
    k.fy = entry.fy;
    k.cx = entry.cx;
    k.cy = entry.cy;
    k.k1 = entry.k1;
    k.k2 = entry.k2;
    k.p1 = entry.p1;
    k.p2 = entry.p2;
    camera.camera_from_world = entry.camera_from_world;
    cameras[name] = camera;
  }
  return cameras;
}

}  // namespace headfit
