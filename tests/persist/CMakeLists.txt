# Persistence: the snapshot format and atomic file I/O (unit), and occ4d-server processes killed
# with -9, restarted on corrupt or truncated snapshots, and snapshotting onto a full disk.
occ4d_add_test(test_snapshot SOURCES test_snapshot.cpp LIBS occ4d_snapshot occ4d_box_scene)
occ4d_add_test(test_persist_process
  SOURCES test_persist_process.cpp
  ROOT_CASES "PersistProcess.FullDiskIsReportedAndServingContinues"
  LIBS occ4d::client occ4d_box_scene occ4d_snapshot
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
target_include_directories(test_persist_process PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
add_dependencies(test_persist_process occ4d-server)
