# server/core/: the time-layered map (OctoMap layers, fusion, queries, eviction) and its
# per-voxel reference. Depends on model/core and OctoMap (and TBB for parallel fusion) only:
# no DDS, no export, no planner; ServerConfig is server/config.
find_package(TBB REQUIRED)
add_library(occ4d_server_core
  src/layer_tree.cpp
  src/time_layered_map.cpp
  src/map_clock.cpp
  src/resample.cpp
  src/flow_follow.cpp
  src/naive_fusion.cpp)
add_library(occ4d::server_core ALIAS occ4d_server_core)
add_library(occ4d::map ALIAS occ4d_server_core)  # its name in the installed package
target_include_directories(occ4d_server_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(occ4d_server_core SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(occ4d_server_core PUBLIC occ4d::model_core ${OCTOMAP_LIBRARIES})
# Fusion's parallel-for is behind a private header (src/parallel.hpp): users need not see TBB.
target_link_libraries(occ4d_server_core PRIVATE TBB::tbb)
occ4d_target_options(occ4d_server_core)
