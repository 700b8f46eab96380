# Benchmarks (Google Benchmark). Run e.g.
#   build/bench/fit_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(fit_bench fit_bench.cc)
  target_link_libraries(fit_bench PRIVATE headfit_fitting headfit_fitting_test_models
                        headfit_models benchmark::benchmark)
else()
  message(STATUS "Google Benchmark not found: bench/ not built (apt-get install libbenchmark-dev)")
endif()
