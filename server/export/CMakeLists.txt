# server/export/: what the map's layers become outside the server.
#   occ4d_export  PCD / PLY (PCL), .bt / .ot (OctoMap), safe export paths      -> occ4d::export
#   occ4d_render  BEV images, strips, GIF / AVI animations (OpenCV)           -> occ4d::render
# PCL and OpenCV stay PRIVATE: the public headers are plain C++ (plus Eigen / cv::Mat for render),
# so the server does not pay PCL's compile time in its own files.
find_package(PCL 1.10 REQUIRED COMPONENTS common io)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)

add_library(occ4d_export
  src/export_common.cpp
  src/export_path.cpp
  src/export_layers.cpp
  src/pcl_io.cpp
  src/octomap_io.cpp)
add_library(occ4d::export ALIAS occ4d_export)
target_include_directories(occ4d_export PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# SYSTEM: PCL's and OctoMap's headers do not pass -Wpedantic -Werror.
target_include_directories(occ4d_export SYSTEM PRIVATE ${PCL_INCLUDE_DIRS} ${OCTOMAP_INCLUDE_DIRS})
target_compile_definitions(occ4d_export PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(occ4d_export
  PUBLIC occ4d::model_core Eigen3::Eigen
  PRIVATE ${PCL_LIBRARIES} ${OCTOMAP_LIBRARIES})
occ4d_target_options(occ4d_export)

add_library(occ4d_render
  src/render.cpp
  src/gif_writer.cpp
  src/animation.cpp)
add_library(occ4d::render ALIAS occ4d_render)
target_include_directories(occ4d_render PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(occ4d_render SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(occ4d_render PUBLIC occ4d::model_core Eigen3::Eigen ${OpenCV_LIBS})
occ4d_target_options(occ4d_render)
