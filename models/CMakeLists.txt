# Parametric head models: the interface, LAD, morph-target folders, black box.
add_library(headfit_models
  model.cc
)
target_include_directories(headfit_models PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(headfit_models PUBLIC headfit_core)
