// Fit time and final loss per solver on the LAD head (if ../shared/data is
// present), the sample morph model and a generated 100k-vertex, K = 200
// linear model. The data: C = T(alpha*) for a random alpha* plus Gaussian
// vertex noise of 0.05% of the head size, so that the optimum has a non-zero
// loss that all solvers must reach.
//
//   fit_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// Counters: loss (final F), param_error (max |alpha - alpha*|), iterations,
// evals (model evaluations per fit).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <string>

#include "core/mesh.h"
#include "fitting/fit.h"
#include "fitting/test_models.h"
#include "models/model.h"

namespace headfit {
namespace {

struct Case {
  std::unique_ptr<HeadModel> model;
  Vertices target;
  Eigen::VectorXd truth;
};

const std::filesystem::path kSource = HEADFIT_SOURCE_DIR;

Case MakeCase(std::unique_ptr<HeadModel> model, uint32_t seed) {
  Case c;
  c.model = std::move(model);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  c.truth = c.model->NeutralAlpha();
  for (int k = 0; k < c.model->NumParams(); ++k) {
    if (c.model->Params()[k].fitted) c.truth[k] = uni(rng);
  }
  c.target = c.model->Evaluate(c.truth);
  const double sigma = 5e-4 * BoundingBoxSize(c.target).norm();
  std::normal_distribution<double> normal(0.0, sigma);
  for (Eigen::Index i = 0; i < c.target.rows(); ++i) {
    for (int d = 0; d < 3; ++d) c.target(i, d) += normal(rng);
  }
  return c;
}

Case* GetCase(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Case>> cases;
  auto it = cases.find(name);
  if (it != cases.end()) return it->second.get();
  std::unique_ptr<HeadModel> model;
  if (name == "lad") {
    const auto path = kSource / "../shared/data/lad/avatar_lad.xml";
    if (!std::filesystem::exists(path)) return nullptr;
    model = LoadModel(path);
  } else if (name == "sample") {
    model = LoadModel(kSource / "sample_data/model");
  } else {
    model = testing::MakeLargeLinearModel();
  }
  auto c = std::make_unique<Case>(MakeCase(std::move(model), 11));
  Case* raw = c.get();
  cases[name] = std::move(c);
  return raw;
}

void BM_Fit(benchmark::State& state, const std::string& model_name, const std::string& solver) {
  Case* c = GetCase(model_name);
  if (c == nullptr) {
    state.SkipWithError("model not available");
    return;
  }
  FitOptions options;
  options.solver = solver;
  FitResult result;
  for (auto _ : state) {
    result = FitModel(*c->model, c->target, options);
    benchmark::ClobberMemory();
  }
  state.counters["loss"] = benchmark::Counter(result.loss);
  if (std::getenv("FIT_BENCH_VERBOSE") != nullptr) {
    std::fprintf(stderr, "%s/%s loss %.9g err %.3g term %s\n", model_name.c_str(), solver.c_str(),
                 result.loss, (result.alpha - c->truth).cwiseAbs().maxCoeff(),
                 result.termination.c_str());
    // Convergence: loss excess over the final loss, per outer iteration.
    for (double l : result.loss_history) std::fprintf(stderr, " %.2e", l / result.loss - 1.0);
    std::fprintf(stderr, "\n");
  }
  state.counters["param_error"] = (result.alpha - c->truth).cwiseAbs().maxCoeff();
  state.counters["iterations"] = result.iterations;
  state.counters["evals"] = static_cast<double>(result.model_evaluations);
  state.counters["solve_ms"] = result.time_ms;
}

void Register() {
  for (const std::string model : {"lad", "sample", "large"}) {
    for (const std::string solver : {"ceres", "irls", "gd"}) {
      auto* b = benchmark::RegisterBenchmark(("fit/" + model + "/" + solver).c_str(), BM_Fit, model,
                                             solver);
      b->Unit(benchmark::kMillisecond);
      if (solver == "gd" && model == "large") b->Iterations(1);
    }
  }
}

}  // namespace
}  // namespace headfit

int main(int argc, char** argv) {
  headfit::Register();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
