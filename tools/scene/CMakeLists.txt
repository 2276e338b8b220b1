add_library(occ4d_box_scene box_scene.cpp)
target_include_directories(occ4d_box_scene PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(occ4d_box_scene PUBLIC occ4d::model_core)
occ4d_target_options(occ4d_box_scene)
