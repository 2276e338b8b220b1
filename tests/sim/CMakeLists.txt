occ4d_add_test(test_sim
  SOURCES test_scene.cpp test_observation.cpp test_io.cpp test_baselines.cpp test_live_drive.cpp test_raycast.cpp test_traffic.cpp
  LIBS occ4d::sim occ4d::simio occ4d_evaluation
  DEFINITIONS
    OCC4D_SIM_EXE="$<TARGET_FILE:occ4d-sim>"
    OCC4D_EVAL_EXE="$<TARGET_FILE:occ4d-eval>"
    OCC4D_CHECK_NPZ_PY="${CMAKE_CURRENT_SOURCE_DIR}/check_npz.py"
    OCC4D_PYTHON="${PYTHON_EXECUTABLE}")
add_dependencies(test_sim occ4d-sim occ4d-eval)
