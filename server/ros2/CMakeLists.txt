# server/ros2/: time layers as ROS 2 sensor_msgs/PointCloud2 over plain Cyclone DDS.
#   occ4d_ros2        PointCloud2 samples of a LayerCloud and their writers    -> occ4d::ros2
#   ros2_extension    the daemon's hook (config ros2.*), compiled into occ4d_server_daemon
add_library(occ4d_ros2 src/point_cloud.cpp)
add_library(occ4d::ros2 ALIAS occ4d_ros2)
target_include_directories(occ4d_ros2 PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(occ4d_ros2 PUBLIC occ4d::export occ4d::ros2_msgs CycloneDDS::ddsc)
occ4d_target_options(occ4d_ros2)

target_sources(occ4d_server_daemon PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/ros2_extension.cpp)
target_include_directories(occ4d_server_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(occ4d_server_daemon PUBLIC occ4d_ros2)
