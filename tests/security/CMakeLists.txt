# DDS Security: credentials made by tools/security/make-credentials.sh; a secured occ4d-server;
# the world model, a client and outsiders as processes on loopback.
occ4d_add_test(test_security
  SOURCES test_security.cpp
  LIBS nlohmann_json::nlohmann_json occ4d::transport occ4d::ros2
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>"
              OCC4D_SCENE_EXE="$<TARGET_FILE:occ4d-scene>" OCC4D_PROBE_EXE="$<TARGET_FILE:occ4d-reply-probe>"
              OCC4D_MAKE_CREDENTIALS="${PROJECT_SOURCE_DIR}/tools/security/make-credentials.sh")
target_include_directories(test_security PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
add_dependencies(test_security occ4d-server occ4d occ4d-scene occ4d-reply-probe)
