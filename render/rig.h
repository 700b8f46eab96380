// Camera rigs around a head: a horizontal ring, a dome of rings, or poses
// read from a JSON file. Cameras look at the head's centre from a distance
// at which the head spans `fill` of the image height.
#ifndef HEADFIT_RENDER_RIG_H_
#define HEADFIT_RENDER_RIG_H_

#include <string>
#include <vector>

#include "core/mesh.h"
#include "models/model.h"
#include "render/camera.h"

namespace headfit {

struct RigOptions {
  // "ring", "dome", or the path of a JSON file of camera poses.
  std::string rig = "ring";
  // Number of views (ring and dome; a file gives its own count).
  int views = 12;
  // Image size in pixels.
  int width = 1024;
  int height = 768;
  // Lens focal length and sensor width (mm) -> fx = focal/sensor * width.
  double focal_mm = 50.0;
  double sensor_width_mm = 36.0;
  // Azimuth range +-ring_half_angle_deg around the face direction: COLMAP
  // needs overlap between neighbours and the face must stay visible.
  double ring_half_angle_deg = 75.0;
  // Camera height above the head centre, as an elevation angle.
  double ring_elevation_deg = 5.0;
  // Elevations of the dome's rings (the views are split between them).
  std::vector<double> dome_elevations_deg = {-10.0, 15.0, 40.0};
  // Fraction of the image height the head spans (above 1: a close-up).
  double fill = 0.65;

  void Check() const;  // InputError naming "synth.*" options
};

struct RigView {
  std::string name;  // image file name, "view_000.png", ...
  PinholeCamera camera;
};

// Cameras aimed at `vertices` (the rendered mesh, model frame).
std::vector<RigView> MakeRig(const RigOptions& options, const Vertices& vertices,
                             const ModelFrame& frame);

// A rig file: a JSON list (or {"cameras": [...]}) of objects with
// "camera_from_world" (4 rows) and optional "name", "fx", "fy", "cx", "cy";
// missing intrinsics come from `options`. Throws InputError naming the file.
std::vector<RigView> LoadRigFile(const std::string& path, const RigOptions& options);

}  // namespace headfit

#endif  // HEADFIT_RENDER_RIG_H_
