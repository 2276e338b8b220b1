find_package(TBB REQUIRED)
add_library(occ4d_server_core
  src/layer_tree.cpp
  src/time_layered_map.cpp
  src/resample.cpp
  src/flow_follow.cpp
  src/naive_fusion.cpp
  src/config.cpp)
add_library(occ4d::server_core ALIAS occ4d_server_core)
target_include_directories(occ4d_server_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/../export/include>)
target_include_directories(occ4d_server_core SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(occ4d_server_core PUBLIC occ4d::model_core occ4d::planner occ4d::forecast ${OCTOMAP_LIBRARIES} TBB::tbb yaml-cpp)
occ4d_target_options(occ4d_server_core)
