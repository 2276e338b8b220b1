# Integration tests: occ4d-server and the occ4d CLI run as separate processes over Cyclone DDS on
# loopback, each test on its own domain id.
occ4d_add_test(test_integration
  SOURCES test_server_process.cpp
  LIBS occ4d::client occ4d::transport occ4d_box_scene nlohmann_json::nlohmann_json
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>")
add_dependencies(test_integration occ4d-server occ4d)

# FramePublisher: a frame published before discovery is delivered, one the server would refuse
# is refused in the publisher with the server's reason, and without a server publish throws.
occ4d_add_test(test_publisher
  SOURCES test_publisher.cpp
  LIBS occ4d::client occ4d_box_scene
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_publisher occ4d-server)

# Clients cannot read, forge or cancel each other's replies and requests (raw DDS peers against
# the IDL, a real server).
occ4d_add_test(test_isolation
  SOURCES test_isolation.cpp
  LIBS occ4d::client occ4d_box_scene occ4d::transport
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_isolation occ4d-server)

# The server's optional parts (server_extensions.hpp): one that cannot run stops the server with
# its reason.
occ4d_add_test(test_server_parts
  SOURCES test_server_parts.cpp
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_server_parts occ4d-server)

# 128 client processes (the occ4d CLI) at once against one server.
occ4d_add_test(test_many_clients
  SOURCES test_many_clients.cpp
  LIBS occ4d::client occ4d_box_scene nlohmann_json::nlohmann_json
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>")
add_dependencies(test_many_clients occ4d-server occ4d)

occ4d_add_test(test_participant_limit
  SOURCES test_participant_limit.cpp
  LIBS occ4d::client occ4d::transport
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_participant_limit occ4d-server)

# The server's plan against occ4d-plan-eval's BEV path on the same layers.
occ4d_add_test(test_plan_paths
  SOURCES test_plan_paths.cpp
  LIBS occ4d::client occ4d::planner occ4d_box_scene
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_plan_paths occ4d-server)

# occ4d-soak (the tool behind docs/ROBUSTNESS.md's load and fault figures) against a real server.
occ4d_add_test(test_soak_tool
  SOURCES test_soak_tool.cpp
  LIBS nlohmann_json::nlohmann_json
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_SOAK_EXE="$<TARGET_FILE:occ4d-soak>")
add_dependencies(test_soak_tool occ4d-server occ4d-soak)

# occ4d-scene against a real server: it reports the server's verdicts and exits non-zero with the
# server's reason when its frames are refused (run twice: time_backwards).
occ4d_add_test(test_scene_tool
  SOURCES test_scene_tool.cpp
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_SCENE_EXE="$<TARGET_FILE:occ4d-scene>")
add_dependencies(test_scene_tool occ4d-server occ4d-scene)

# The failover group against forged and duplicate heartbeats (issue 30 F1-F3), and the client
# library answered twice per request: real servers, a raw heartbeat writer, occ4d-reply-probe.
occ4d_add_test(test_failover
  SOURCES test_failover.cpp
  LIBS occ4d::client occ4d::transport occ4d_box_scene
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_PROBE_EXE="$<TARGET_FILE:occ4d-reply-probe>")
add_dependencies(test_failover occ4d-server occ4d-reply-probe)

# Issue 29: the server's threads are named, the query path's get query_slice_us, the planning
# workers plan_nice (read from the outside, /proc and sched_getattr).
occ4d_add_test(test_server_threads
  SOURCES test_server_threads.cpp
  LIBS Threads::Threads
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_server_threads occ4d-server)
