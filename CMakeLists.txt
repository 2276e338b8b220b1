cmake_minimum_required(VERSION 3.22)
# C is enabled because Cyclone DDS's idlc generates C sources for the data types.
project(occ4d VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(OCC4D_WERROR "Treat warnings as errors (on in CI)" OFF)
set(OCC4D_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. 'address;undefined' or 'thread'")
option(OCC4D_BUILD_TESTS "Build the GoogleTest suites" ON)
option(OCC4D_BUILD_TOOLS "Build tools (simulator, evaluator, benchmarks)" ON)
option(OCC4D_INSTALL_DEVELOPER_TOOLS "Install occ4d-bench, occ4d-soak and occ4d-plan-data too" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(CompilerOptions)
include(GNUInstallDirs)

find_package(Eigen3 REQUIRED NO_MODULE)
find_package(octomap REQUIRED)
find_package(CycloneDDS REQUIRED)
find_package(yaml-cpp REQUIRED)
# The server, the `occ4d` CLI and every tool parse their command lines with CLI11: found once, here.
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)

add_subdirectory(proto)
add_subdirectory(model)
add_subdirectory(server)
add_subdirectory(client)
# Python bindings (python/): on by default when pybind11 is installed (Debian pybind11-dev).
# One interpreter for everything Python here (the module, the tests, training, PandaSet's pickles):
# the python3 that has Debian's python3-numpy, -torch and -pandas (tools/setup-debian.sh), found
# in /usr/bin before PATH, unless PYTHON_EXECUTABLE says otherwise.
if(NOT DEFINED PYTHON_EXECUTABLE)
  find_program(OCC4D_FOUND_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(NOT OCC4D_FOUND_PYTHON3)
    find_program(OCC4D_FOUND_PYTHON3 NAMES python3)
  endif()
  if(OCC4D_FOUND_PYTHON3)
    set(PYTHON_EXECUTABLE ${OCC4D_FOUND_PYTHON3} CACHE FILEPATH "Python the occ4d module, tests and tools use")
  endif()
endif()
find_package(pybind11 CONFIG QUIET)
option(OCC4D_BUILD_PYTHON "Build the occ4d Python module (pybind11)" ${pybind11_FOUND})
if(OCC4D_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(OCC4D_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(OCC4D_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# find_package(occ4d): occ4d::client with its headers and libraries (cmake/Occ4dPackage.cmake).
include(Occ4dPackage)
