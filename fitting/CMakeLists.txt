# fitting module (see README).
add_library(headfit_fitting INTERFACE)
target_link_libraries(headfit_fitting INTERFACE headfit_core headfit_models)
