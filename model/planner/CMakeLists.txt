# occ4d::planner -- ST-P3 sampler and Drive-OccWorld's occupancy-based cost on BEV layers. Pure:
# no DDS, no files.
add_library(occ4d_planner
  src/bev.cpp
  src/params.cpp
  src/fresnel.cpp
  src/sampler.cpp
  src/cost.cpp
  src/planner.cpp
  src/synthetic.cpp)
add_library(occ4d::planner ALIAS occ4d_planner)
target_include_directories(occ4d_planner PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(occ4d_planner PUBLIC occ4d::model_core)
occ4d_target_options(occ4d_planner)
