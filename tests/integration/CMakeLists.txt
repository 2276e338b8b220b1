# Integration tests: occ4d-server and the occ4d CLI run as separate processes over Cyclone DDS on
# loopback, each test on its own domain id.
occ4d_add_test(test_integration
  SOURCES test_server_process.cpp
  LIBS occ4d::client occ4d_box_scene nlohmann_json::nlohmann_json
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>")
add_dependencies(test_integration occ4d-server occ4d)
