# ROS 2 output without ROS 2: a plain Cyclone DDS subscriber built from proto/ros2's IDL reads the
# PointCloud2 layers a real occ4d-server publishes and checks type name, fields and values.
if(NOT TARGET occ4d_ros2)
  return()
endif()
occ4d_add_test(test_ros2_pointcloud
  SOURCES test_ros2_pointcloud.cpp
  LIBS occ4d::client occ4d::transport occ4d::ros2
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
target_include_directories(test_ros2_pointcloud PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
add_dependencies(test_ros2_pointcloud occ4d-server)

# The pure parts: grid projection, downsampling, the binary Octomap read back by liboctomap.
occ4d_add_test(test_ros2_layer_views
  SOURCES test_ros2_layer_views.cpp
  LIBS occ4d::ros2 ${OCTOMAP_LIBRARIES})
target_include_directories(test_ros2_layer_views SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})

# TF, issue-time stamps, late RViz2- and echo-style readers, only changed layers republished.
occ4d_add_test(test_ros2_late_readers
  SOURCES test_ros2_late_readers.cpp
  LIBS occ4d::client occ4d::transport occ4d::ros2
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
target_include_directories(test_ros2_late_readers PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
add_dependencies(test_ros2_late_readers occ4d-server)

# OccupancyGrid and Octomap (decoded by liboctomap) against the server's own occupancy answers.
occ4d_add_test(test_ros2_grid_octomap
  SOURCES test_ros2_grid_octomap.cpp
  LIBS occ4d::client occ4d::transport occ4d::ros2 ${OCTOMAP_LIBRARIES}
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
target_include_directories(test_ros2_grid_octomap PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_include_directories(test_ros2_grid_octomap SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
add_dependencies(test_ros2_grid_octomap occ4d-server)
