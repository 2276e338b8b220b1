add_library(occ4d_box_scene box_scene.cpp)
target_include_directories(occ4d_box_scene PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(occ4d_box_scene PUBLIC occ4d::model_core)
occ4d_target_options(occ4d_box_scene)

add_executable(occ4d-scene scene_main.cpp)
target_link_libraries(occ4d-scene PRIVATE occ4d_box_scene occ4d::client CLI11::CLI11)
occ4d_target_options(occ4d-scene)
install(TARGETS occ4d-scene RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
