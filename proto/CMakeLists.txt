# proto/: IDL for every DDS type, compiled by Cyclone DDS's idlc into one static data-types
# library (occ4d::msgs) that server and client link. Every *.idl here is part of it.
file(GLOB OCC4D_IDL CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.idl)
list(SORT OCC4D_IDL)
# idlc_generate makes an INTERFACE target whose generated .c files would be compiled into every
# consumer (duplicate symbols when two consumers meet); wrap them into one static library.
idlc_generate(TARGET occ4d_msgs_idl FILES ${OCC4D_IDL}
              INCLUDES ${CMAKE_CURRENT_SOURCE_DIR} WARNINGS no-implicit-extensibility)
add_library(occ4d_msgs STATIC)
# BUILD_INTERFACE: the generated sources are compiled in here; an installed consumer must not
# see the INTERFACE target that lists them.
target_link_libraries(occ4d_msgs PRIVATE $<BUILD_INTERFACE:occ4d_msgs_idl> PUBLIC CycloneDDS::ddsc)
target_include_directories(occ4d_msgs PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>)
add_library(occ4d::msgs ALIAS occ4d_msgs)

# DDS plumbing shared by server and client: joining a domain with occ4d's config, QoS,
# topic names, reply partitions, and conversions between model structs and DDS samples.
add_subdirectory(transport)
# ROS 2 messages (sensor_msgs/PointCloud2 and what it uses) for the server/ros2 publisher.
add_subdirectory(ros2)
