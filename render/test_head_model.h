// An in-memory head-like model for tests: an ellipsoid skull with a nose
// bump, two parameters (width, nose length) and all 68 iBUG landmarks bound
// by barycentric coordinates on its front. Units mm, up +y, forward +z.
#ifndef HEADFIT_RENDER_TEST_HEAD_MODEL_H_
#define HEADFIT_RENDER_TEST_HEAD_MODEL_H_

#include <memory>

#include "models/model.h"

namespace headfit {

// `rings` x 2*`rings` UV-sphere resolution (48 gives about 4.6k faces).
std::unique_ptr<HeadModel> MakeTestHeadModel(int rings = 48);

}  // namespace headfit

#endif  // HEADFIT_RENDER_TEST_HEAD_MODEL_H_
