// A small non-linear black-box head generator, the example for the command
// model protocol (models/README.md):
//   headfit_blackbox_example --base BASE.obj --params params.json -o OUT.obj
// It bends a base mesh (the sample head) with coupled and saturating
// parameters, so that nothing about it is linear: widening saturates (tanh),
// the nose bump's height depends on the width, the jaw drop is quadratic and
// the head turn is a rotation. Parameters (raw values from params.json
// {"params": {...}}; missing ones are 0): width, height, nose, turn, jaw.
#include <cmath>
#include <iostream>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "core/mesh.h"

namespace {

double Param(const headfit::Json& params, const char* name) {
  if (!params.contains(name)) return 0.0;
  if (!params[name].is_number()) {
    throw headfit::InputError(std::string("parameter ") + name + " is not a number");
  }
  return params[name].get<double>();
}

int Run(int argc, char** argv) {
  std::string base, params_path, out;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help") {
      std::cout << "usage: headfit_blackbox_example --base BASE.obj --params P.json -o OUT\n";
      return 0;
    }
    if (i + 1 >= argc) throw headfit::InputError("missing value after " + arg);
    if (arg == "--base") {
      base = argv[++i];
    } else if (arg == "--params") {
      params_path = argv[++i];
    } else if (arg == "-o") {
      out = argv[++i];
    } else {
      throw headfit::InputError("unknown argument " + arg);
    }
  }
  if (base.empty() || params_path.empty() || out.empty()) {
    throw headfit::InputError("need --base, --params and -o");
  }
  const headfit::Json json = headfit::ReadJsonFile(params_path);
  const headfit::Json params = json.value("params", headfit::Json::object());
  const double width = Param(params, "width");
  const double height = Param(params, "height");
  const double nose = Param(params, "nose");
  const double turn = Param(params, "turn");
  const double jaw = Param(params, "jaw");

  headfit::Mesh mesh = headfit::ReadMesh(base);
  const double sx = 1.0 + 0.12 * std::tanh(1.5 * width);  // saturating
  const double sy = 1.0 + 0.08 * height;
  const double bump = 10.0 * std::tanh(nose) * (1.0 + 0.5 * width);  // coupled
  const double angle = 0.25 * turn;
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    double x = mesh.vertices(i, 0);
    double y = mesh.vertices(i, 1);
    double z = mesh.vertices(i, 2);
    // Nose bump: a smooth bell around the nose tip (+z front, y ~ -28 mm).
    const double d2 = (x * x + (y + 25.0) * (y + 25.0)) / (18.0 * 18.0);
    if (z > 60.0) z += bump * std::exp(-d2);
    // Jaw drop: below the mouth, quadratic in the parameter.
    if (y < -60.0) y -= 12.0 * jaw * jaw * std::tanh((-60.0 - y) / 20.0);
    x *= sx;
    y *= sy;
    // Turn about the vertical axis.
    const double c = std::cos(angle);
    const double s = std::sin(angle);
    const double xr = c * x + s * z;
    const double zr = -s * x + c * z;
    mesh.vertices(i, 0) = xr;
    mesh.vertices(i, 1) = y;
    mesh.vertices(i, 2) = zr;
  }
  headfit::WriteMesh(out, mesh);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "headfit_blackbox_example: " << e.what() << "\n";
    return 1;
  }
}
