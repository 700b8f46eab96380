# render module (see README).
add_library(headfit_render INTERFACE)
target_link_libraries(headfit_render INTERFACE headfit_core headfit_models)
