# proto/ros2/: the ROS 2 messages occ4d publishes, written from the ROS 2 message definitions in
# the layout and with the DDS type names ROS 2 uses (module <pkg>::msg::dds_, struct <Name>_), so
# ROS 2 tools on the same domain see sensor_msgs::msg::dds_::PointCloud2_. Compiled like proto/
# into one static library; no ROS 2 installation is needed.
file(GLOB_RECURSE OCC4D_ROS2_IDL CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.idl)
list(SORT OCC4D_ROS2_IDL)
idlc_generate(TARGET occ4d_ros2_msgs_idl FILES ${OCC4D_ROS2_IDL} BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR}
              INCLUDES ${CMAKE_CURRENT_SOURCE_DIR} WARNINGS no-implicit-extensibility)
add_library(occ4d_ros2_msgs STATIC)
target_link_libraries(occ4d_ros2_msgs PRIVATE $<BUILD_INTERFACE:occ4d_ros2_msgs_idl> PUBLIC CycloneDDS::ddsc)
target_include_directories(occ4d_ros2_msgs PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>)
add_library(occ4d::ros2_msgs ALIAS occ4d_ros2_msgs)
