// An in-memory head-like model for tests: an ellipsoid skull with a nose
// bump, two parameters (width, nose length) and all 68 iBUG landmarks bound
// by barycentric coordinates on its front. Units mm, up +y, forward +z.
#ifndef HEADFIT_RENDER_TEST_HEAD_MODEL_H_
#define HEADFIT_RENDER_TEST_HEAD_MODEL_H_

#include <memory>
#include <string>

#include "models/model.h"

namespace headfit {

// `rings` x 2*`rings` UV-sphere resolution (48 gives about 4.6k faces).
std::unique_ptr<HeadModel> MakeTestHeadModel(int rings = 48);

// A closed UV sphere as a render part of `kind` (e.g. "eyeball"), its local
// frame (RenderPart::local, unscaled: unit sphere) with +X along `forward`
// and +Z along the part of `up` orthogonal to it.
RenderPart MakeSpherePart(const Eigen::Vector3d& centre, double radius,
                          const Eigen::Vector3d& forward, const Eigen::Vector3d& up,
                          const std::string& kind = "eyeball", int rings = 24);

}  // namespace headfit

#endif  // HEADFIT_RENDER_TEST_HEAD_MODEL_H_
