occ4d_add_test(test_import_format
  SOURCES test_format.cpp
  LIBS occ4d::sim occ4d::simio nlohmann_json::nlohmann_json)

if(TARGET occ4d-import)
  # The real nuScenes sequence (CC BY-NC-SA: read in place, never copied into the repository).
  set(OCC4D_REAL_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data/nuscenes-lidarseg-sequence"
      CACHE PATH "occ4d's import format copy of the real nuScenes sequence (tests/import)")
  set(_defs
    OCC4D_IMPORT_EXE="$<TARGET_FILE:occ4d-import>"
    OCC4D_REAL_DATA_DIR="${OCC4D_REAL_DATA_DIR}"
    OCC4D_EVAL_EXE="$<TARGET_FILE:occ4d-eval>")
  set(_deps occ4d-import occ4d-eval)
  if(TARGET occ4d-forecast-eval)
    list(APPEND _defs OCC4D_FORECAST_EVAL_EXE="$<TARGET_FILE:occ4d-forecast-eval>")
    list(APPEND _deps occ4d-forecast-eval)
  endif()
  occ4d_add_test(test_import_real
    SOURCES test_real.cpp
    LABELS data
    LIBS occ4d::import occ4d::sim occ4d::simio nlohmann_json::nlohmann_json
    DEFINITIONS ${_defs})
  add_dependencies(test_import_real ${_deps})
  # PandaSet scene 002 in its devkit layout (PandaSet's licence: read in place, never copied).
  set(OCC4D_PANDASET_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data/pandaset-002"
      CACHE PATH "PandaSet scene in the devkit layout (lidar/, annotations/) for tests/import")
  set(_ps_defs
    OCC4D_IMPORT_EXE="$<TARGET_FILE:occ4d-import>"
    OCC4D_PANDASET_DATA_DIR="${OCC4D_PANDASET_DATA_DIR}"
    OCC4D_PYTHON3="${OCC4D_PYTHON3}"
    OCC4D_PANDASET_SCRIPT="${OCC4D_PANDASET_SCRIPT}")
  set(_ps_deps occ4d-import)
  if(TARGET occ4d-forecast-eval)
    list(APPEND _ps_defs OCC4D_FORECAST_EVAL_EXE="$<TARGET_FILE:occ4d-forecast-eval>")
    list(APPEND _ps_deps occ4d-forecast-eval)
  endif()
  if(TARGET occ4d-plan-eval)
    list(APPEND _ps_defs OCC4D_PLAN_EVAL_EXE="$<TARGET_FILE:occ4d-plan-eval>")
    list(APPEND _ps_deps occ4d-plan-eval)
  endif()
  occ4d_add_test(test_import_pandaset
    SOURCES test_pandaset.cpp
    LABELS data
    LIBS occ4d::import occ4d::sim occ4d::simio nlohmann_json::nlohmann_json
    DEFINITIONS ${_ps_defs})
  add_dependencies(test_import_pandaset ${_ps_deps})
  occ4d_add_test(test_import_cli
    SOURCES test_cli.cpp test_raycast.cpp
    LIBS occ4d::import occ4d::sim occ4d::simio nlohmann_json::nlohmann_json
    DEFINITIONS OCC4D_IMPORT_EXE="$<TARGET_FILE:occ4d-import>")
  add_dependencies(test_import_cli occ4d-import)
endif()
