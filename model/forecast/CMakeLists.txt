# Action-conditioned forecasters (DESIGN.md "World model"): the kinematic default, the static
# baseline, the ego motion an action implies and ego-centric future windows. Pure: no DDS, no files.
add_library(occ4d_forecast
  src/forecaster.cpp
  src/ego_motion.cpp
  src/motion.cpp
  src/instances.cpp
  src/kinematic.cpp
  src/static_forecaster.cpp
  src/ego_windows.cpp)
add_library(occ4d::forecast ALIAS occ4d_forecast)
target_include_directories(occ4d_forecast PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(occ4d_forecast PUBLIC occ4d::model_core)
occ4d_target_options(occ4d_forecast)
