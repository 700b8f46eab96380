// `headfit synth`: photographs of a model at known parameters, with ground
// truth (truth.json, truth.obj) and an intrinsics sidecar for ingest.
//
// truth.json:
//   {"format": "headfit-truth/1", "model": MODEL as given,
//    "model_from_truth_dir": the same relative to the photos (or null),
//    "model_kind", "model_name", "params": {name: alpha}, "raw_values": {name:
//    raw}, "mesh": "truth.obj", "image_size": [w, h], "pixel_convention":
//    "0-based, pixel centres at integer coordinates", "views": {"view_000.png":
//    {"fx", "fy", "cx", "cy",
//              "camera_from_world": 4 rows (model frame -> camera, OpenCV
//              axes), "landmarks": 68 x [x, y, visible(1/0)]; a landmark the
//              model does not bind is [null, null, 0]}}}
// intrinsics.json: {"images": {name: {"fx", "fy", "cx", "cy", "focal_mm",
//                   "sensor_width_mm"}}}, since PNG carries no EXIF.
#ifndef HEADFIT_RENDER_SYNTH_H_
#define HEADFIT_RENDER_SYNTH_H_

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/file_util.h"
#include "models/model.h"
#include "render/appearance.h"
#include "render/camera.h"
#include "render/rasterizer.h"
#include "render/renderer.h"
#include "render/rig.h"

namespace headfit {

struct SynthOptions {
  RigOptions rig;
  RenderOptions render;
  AppearanceOptions appearance;
  // --random: fitted parameters drawn uniformly in [random_lo, random_hi].
  double random_lo = 0.2;
  double random_hi = 0.8;
  // A landmark is visible when the depth buffer at its pixel is no nearer
  // than its own depth minus this fraction of that depth.
  double visibility_tolerance = 0.01;
  // Draw the model's render-only parts (HeadModel::RenderParts: LAD's
  // eyeballs). They are occluders for the landmark visibility too.
  bool render_parts = true;

  void Check() const;
};

// {"params": {name: value01}}; parameters it does not name stay neutral.
// Throws InputError naming the file for unknown names or values off [0, 1].
Eigen::VectorXd ReadParamsFile(const std::filesystem::path& path, const HeadModel& model);

// Neutral alpha with every fitted parameter drawn uniformly in [lo, hi].
Eigen::VectorXd RandomAlpha(const HeadModel& model, uint64_t seed, double lo, double hi);

struct ProjectedLandmark {
  int ibug_index = 0;  // 1..68
  bool bound = false;  // the model has a binding for it
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double depth = 0.0;    // camera-space z
  bool visible = false;  // in front, in the image and not occluded
};

// All 68 iBUG landmarks of `vertices` projected into `camera`, visibility
// from `buffers` (rendered with the same camera and mesh, and the render
// parts if any: whatever is drawn in front of a landmark hides it).
std::vector<ProjectedLandmark> ProjectLandmarks(const LandmarkMap& landmarks,
                                                const Vertices& vertices, const Faces& faces,
                                                const PinholeCamera& camera,
                                                const RasterBuffers& buffers,
                                                double visibility_tolerance);

// Renders every view of the rig into `out_dir` (created) and writes the
// truth files. `model_reference` is the MODEL string recorded in truth.json.
// Stale view_*.png files from an earlier, larger run are removed.
void SynthesizePhotos(const HeadModel& model, const std::string& model_reference,
                      const Eigen::VectorXd& alpha, const SynthOptions& options,
                      const std::filesystem::path& out_dir);

}  // namespace headfit

#endif  // HEADFIT_RENDER_SYNTH_H_
