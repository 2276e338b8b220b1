# occ4d::metrics: the paper's forecasting and planning metrics (Drive-OccWorld appendix "Metrics",
# Cam4DOcc / ST-P3 protocols). Pure: sparse voxel lists in, numbers out; no files, no DDS.
add_library(occ4d_metrics
  src/occupancy.cpp
  src/vpq.cpp
  src/planning.cpp)
add_library(occ4d::metrics ALIAS occ4d_metrics)
target_include_directories(occ4d_metrics PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(occ4d_metrics PUBLIC occ4d::model_core Eigen3::Eigen)
occ4d_target_options(occ4d_metrics)
