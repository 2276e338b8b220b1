# server/ros2/: time layers as ROS 2 sensor_msgs/PointCloud2 over plain Cyclone DDS.
#   occ4d_ros2        PointCloud2 / TF / OccupancyGrid / Octomap samples, their writers, and the
#                     pure parts (grid projection, downsampling, binary Octomap) -> occ4d::ros2
#   occ4d_ros2_extension  the daemon's part (config ros2.*, server_extensions.hpp)     -> occ4d-server
add_library(occ4d_ros2 src/point_cloud.cpp src/messages.cpp src/layer_views.cpp)
add_library(occ4d::ros2 ALIAS occ4d_ros2)
target_include_directories(occ4d_ros2 PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_include_directories(occ4d_ros2 SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(occ4d_ros2 PUBLIC occ4d::export occ4d::ros2_msgs CycloneDDS::ddsc Eigen3::Eigen
                      PRIVATE ${OCTOMAP_LIBRARIES})
occ4d_target_options(occ4d_ros2)

add_library(occ4d_ros2_extension STATIC src/ros2_extension.cpp)
target_include_directories(occ4d_ros2_extension PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(occ4d_ros2_extension PUBLIC occ4d_ros2 occ4d_server_daemon)
occ4d_target_options(occ4d_ros2_extension)
