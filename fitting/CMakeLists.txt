# fitting: recover alpha from the calibrated model C (see README.md).
add_library(headfit_fitting
  box_qp.cc
  fit.cc
  correspondence.cc
  fit_options.cc
  fit_outputs.cc
  identifiability.cc
  loss.cc
  normal_equations.cc
  region_weights.cc
  solvers.cc
  tangential_metric.cc
  weights.cc
)
target_include_directories(headfit_fitting PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_fitting
  PUBLIC headfit_core headfit_models
  PRIVATE Ceres::ceres)

# In-memory test models (tests and benchmarks only).
add_library(headfit_fitting_test_models STATIC test_models.cc)
target_link_libraries(headfit_fitting_test_models PUBLIC headfit_models)

headfit_add_test(NAME fitting_test
  SOURCES box_qp_test.cc loss_test.cc fit_test.cc identifiability_test.cc
          fit_outputs_test.cc real_models_test.cc region_weights_test.cc
          normal_equations_test.cc tangential_metric_test.cc
          landmark_term_test.cc correspondence_test.cc
  LIBS headfit_fitting headfit_fitting_test_models)

headfit_add_test(NAME fitting_slow_test
  SOURCES fit_slow_test.cc
  LIBS headfit_fitting headfit_fitting_test_models
  LABELS slow)
