// In-memory head models for the fitting tests and benchmarks: a procedural
// head-like mesh (an ellipsoid band with a duplicated UV seam, like real
// models) with random, localised, sparse morph targets.
#ifndef HEADFIT_FITTING_TEST_MODELS_H_
#define HEADFIT_FITTING_TEST_MODELS_H_

#include <cstdint>
#include <memory>
#include <string>

#include "models/model.h"

namespace headfit::testing {

struct TestModelSpec {
  enum class Kind {
    kLinear,     // T = O + sum_k (alpha_k - n_k) D_k, analytic Jacobian
    kPiecewise,  // different targets below / above the neutral value (kinks)
    kBlackBox,   // non-linear, no Jacobian (counts calls like a command)
  };
  Kind kind = Kind::kLinear;
  int rings = 30;     // vertex rows (latitude)
  int segments = 40;  // vertex columns (longitude), plus a seam copy
  int num_params = 12;
  double support_fraction = 0.1;  // share of vertices each target moves
  double amplitude = 0.05;        // peak displacement / head size
  uint32_t seed = 1;
  bool importance = true;  // false: no importance data (uniform)
  // Importance 0 on the back half, and one extra target only there.
  bool zero_weight_back_target = false;
  // Add a parameter whose target equals parameter 0's (near duplicate).
  bool duplicate_target = false;
  // Add a non-fitted parameter.
  bool fixed_param = false;
};

// Builds a model per the spec. Heads are ~200 units tall (mm-like).
std::unique_ptr<HeadModel> MakeTestModel(const TestModelSpec& spec);

// ~100k vertices (318 x 320 + seam), K = 200, each target ~2% of vertices.
std::unique_ptr<HeadModel> MakeLargeLinearModel(uint32_t seed = 7);

}  // namespace headfit::testing

#endif  // HEADFIT_FITTING_TEST_MODELS_H_
