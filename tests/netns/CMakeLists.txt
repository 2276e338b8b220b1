# Beyond one host: occ4d-server, a standby and clients in network namespaces joined by veth
# pairs on a bridge (needs root and iproute2), with the Cyclone configuration in this folder.
add_executable(occ4d-reply-probe reply_probe.cpp)
target_link_libraries(occ4d-reply-probe PRIVATE occ4d::transport CLI11::CLI11)
occ4d_target_options(occ4d-reply-probe)

occ4d_add_test(test_netns
  SOURCES test_netns.cpp
  LABELS root
  LIBS nlohmann_json::nlohmann_json occ4d::model_core
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>"
              OCC4D_SCENE_EXE="$<TARGET_FILE:occ4d-scene>" OCC4D_PROBE_EXE="$<TARGET_FILE:occ4d-reply-probe>"
              OCC4D_NETNS_CYCLONE_XML="${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-netns.xml")
target_include_directories(test_netns PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
add_dependencies(test_netns occ4d-server occ4d occ4d-scene occ4d-reply-probe)
# The two tests make namespaces with the same addresses on separate bridges; they may run at once.
