# The learned planner against its Python side (model/learned_planner/): the C++ scores (OpenCV dnn,
# the compiled-in model) compared with PyTorch on the same candidate rows, and a training smoke
# test whose ONNX export occ4d-plan-eval must load and plan with. Needs the project's python3 (PYTHON_EXECUTABLE) with
# python3-torch and python3-numpy (tools/setup-debian.sh). Named LearnedPython.* so that the
# sanitizer stages (which do not build the tools) leave them out with the forecaster's.
add_executable(occ4d-learned-planner-dump score_dump.cpp)
target_link_libraries(occ4d-learned-planner-dump PRIVATE occ4d::planner occ4d::simio)
occ4d_target_options(occ4d-learned-planner-dump)
foreach(case PlannerParity PlannerTrainingSmoke)
  add_test(NAME LearnedPython.${case}
    COMMAND ${PYTHON_EXECUTABLE} -m unittest -v test_learned_planner.LearnedPlannerPython.test_${case}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(LearnedPython.${case} PROPERTIES TIMEOUT 1200 ENVIRONMENT
    "OCC4D_PLAN_DATA=$<TARGET_FILE:occ4d-plan-data>;OCC4D_PLAN_EVAL=$<TARGET_FILE:occ4d-plan-eval>;OCC4D_LEARNED_PLANNER_DUMP=$<TARGET_FILE:occ4d-learned-planner-dump>;OCC4D_LEARNED_PLANNER_DIR=${PROJECT_SOURCE_DIR}/model/learned_planner;PYTHONDONTWRITEBYTECODE=1")
endforeach()
add_dependencies(occ4d-learned-planner-dump occ4d-plan-data occ4d-plan-eval)
