# calibration module (see README).
add_library(headfit_calibration INTERFACE)
target_link_libraries(headfit_calibration INTERFACE headfit_core headfit_models)
