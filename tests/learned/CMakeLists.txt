# The learned forecaster against its Python side (model/learned/): the C++ encoder and cv::dnn
# output compared with the Python encoder and PyTorch on a simulated sequence, and a training
# smoke test of a few steps whose ONNX export must load and run in OpenCV. Needs the project's python3 (PYTHON_EXECUTABLE)
# with python3-torch and python3-numpy (tools/setup-debian.sh).
add_executable(occ4d-learned-dump learned_dump.cpp)
target_link_libraries(occ4d-learned-dump PRIVATE occ4d::forecast occ4d::sim occ4d::simio)
occ4d_target_options(occ4d-learned-dump)
foreach(case Parity TrainingSmoke ServerModelFile)
  add_test(NAME LearnedPython.${case}
    COMMAND ${PYTHON_EXECUTABLE} -m unittest -v test_learned.LearnedPython.test_${case}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(LearnedPython.${case} PROPERTIES TIMEOUT 1200 ENVIRONMENT
    "OCC4D_SIM=$<TARGET_FILE:occ4d-sim>;OCC4D_LEARNED_DUMP=$<TARGET_FILE:occ4d-learned-dump>;OCC4D_SERVER=$<TARGET_FILE:occ4d-server>;OCC4D_FORECAST_EVAL=$<TARGET_FILE:occ4d-forecast-eval>;OCC4D_LEARNED_DIR=${PROJECT_SOURCE_DIR}/model/learned;PYTHONDONTWRITEBYTECODE=1")
endforeach()
add_dependencies(occ4d-learned-dump occ4d-sim occ4d-server occ4d-forecast-eval)
