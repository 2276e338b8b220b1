# Robustness: hostile peers written against the IDL (raw Cyclone C API, not occ4d::client) send
# malformed frames and requests to a real occ4d-server process; each must be refused with its
# reason, the map unchanged, the server's memory bounded. Each test file has its own DDS domains.
#
# Test files plug in with one occ4d_add_test each: test_hostile_frames.cpp (frames),
# test_hostile_requests.cpp (requests, added by its owner).
occ4d_add_test(test_robustness_frames
  SOURCES test_hostile_frames.cpp test_frame_conversion.cpp test_time_sources.cpp
  LIBS occ4d::client occ4d::transport occ4d_box_scene
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_robustness_frames occ4d-server)
target_include_directories(test_robustness_frames PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../integration)

occ4d_add_test(test_hostile_requests
  SOURCES test_hostile_requests.cpp
  LIBS occ4d::client occ4d_box_scene occ4d::transport
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_hostile_requests occ4d-server)

# Issue 30 D1/D2: sessions that never read their replies, streamed replies nobody takes.
occ4d_add_test(test_session_bounds
  SOURCES test_session_bounds.cpp
  LIBS occ4d::client occ4d_box_scene occ4d::transport
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_session_bounds occ4d-server)

# Issue 30 D4: the largest legal frames at the rate a producer may send them.
# SERIAL: its frames take two cores and ~3 GB; tests beside it would measure that, not themselves.
occ4d_add_test(test_large_frames SERIAL
  SOURCES test_large_frames.cpp
  LIBS occ4d::client occ4d::transport
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_large_frames occ4d-server)
target_include_directories(test_large_frames PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../integration)
