# pytest suites of the occ4d Python module (python/) against a real occ4d-server process, and the
# examples (world-model loop publishing forecasts, planner querying them) run as programs.
if(NOT TARGET occ4d_python)
  return()
endif()
add_test(NAME python_pytest
         COMMAND ${PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python_pytest PROPERTIES TIMEOUT 600
  ENVIRONMENT "PYTHONPATH=${OCC4D_PYTHON_MODULE_DIR};OCC4D_SERVER_EXE=$<TARGET_FILE:occ4d-server>;OCC4D_TEST_DOMAIN=192;OCC4D_EXAMPLES_DIR=${PROJECT_SOURCE_DIR}/python/examples")
