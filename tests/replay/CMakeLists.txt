# occ4d-replay: its schedule (unit), and the tool against occ4d-server processes; unknown space
# over DDS (a masked observation into a real server).
occ4d_add_test(test_replay
  SOURCES test_schedule.cpp test_unknown_dds.cpp test_replay_process.cpp
  LIBS occ4d_replay occ4d::client nlohmann_json::nlohmann_json
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>"
              OCC4D_REPLAY_EXE="$<TARGET_FILE:occ4d-replay>" OCC4D_SIM_EXE="$<TARGET_FILE:occ4d-sim>")
target_include_directories(test_replay PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
add_dependencies(test_replay occ4d-server occ4d occ4d-replay occ4d-sim)

# The real sequence of issue 12 through occ4d-import (its data lives outside the repository).
if(TARGET occ4d-import)
  occ4d_add_test(test_replay_real
    SOURCES test_replay_real.cpp
    LABELS data
    LIBS nlohmann_json::nlohmann_json
    DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>"
                OCC4D_REPLAY_EXE="$<TARGET_FILE:occ4d-replay>" OCC4D_IMPORT_EXE="$<TARGET_FILE:occ4d-import>"
                OCC4D_REAL_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/nuscenes-lidarseg-sequence")
  target_include_directories(test_replay_real PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
  add_dependencies(test_replay_real occ4d-server occ4d occ4d-replay occ4d-import)
else()
  message(STATUS "tests/replay: occ4d-import is not built, so the real-sequence replay test is not either")
endif()
