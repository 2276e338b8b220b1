# pytest suites of the occ4d Python module (python/) against a real occ4d-server process, and the
# examples (world-model loop publishing forecasts, planner querying them) run as programs. Domains:
# OCC4D_TEST_DOMAIN (192) for the modules on conftest's `server` fixture, 195 (no server), and
# 156-160 for the modules that start their own server (test_cancel 156, test_export_render 157,
# test_options 158, test_parity 160). The occ4d CLI names streamed files as Python must.
if(NOT TARGET occ4d_python)
  return()
endif()
add_test(NAME python_pytest
         COMMAND ${PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python_pytest PROPERTIES TIMEOUT 600
  ENVIRONMENT "PYTHONPATH=${OCC4D_PYTHON_MODULE_DIR};OCC4D_SERVER_EXE=$<TARGET_FILE:occ4d-server>;OCC4D_CLI_EXE=$<TARGET_FILE:occ4d>;OCC4D_TEST_DOMAIN=192;OCC4D_EXAMPLES_DIR=${PROJECT_SOURCE_DIR}/python/examples")

# pip install --no-build-isolation ./python in a fresh venv, offline, then a round trip from it.
# The module is built again (in the venv's CMake build dir); the compiler launcher of this build
# (ccache) is handed on. Domain 198 (tests/integration/test_domains.hpp kPythonPip).
set(_pip_cmake_args "-DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE}")
if(CMAKE_CXX_COMPILER_LAUNCHER)
  string(APPEND _pip_cmake_args " -DCMAKE_CXX_COMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER} -DCMAKE_C_COMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}")
endif()
add_test(NAME python_pip_venv
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_pip_venv.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}
                 $<TARGET_FILE:occ4d-server> 198 ${PYTHON_EXECUTABLE} "${_pip_cmake_args}")
set_tests_properties(python_pip_venv PROPERTIES TIMEOUT 1800)
