find_package(GTest REQUIRED)
include(GoogleTest)

# Suites whose cases exercise threads (server ingest/dispatch/worker threads, forecaster, cancels):
# labelled `concurrency`, which tools/test.sh runs under ThreadSanitizer.
set(OCC4D_CONCURRENCY_TESTS test_server_daemon test_integration test_isolation test_robustness_frames
                            test_hostile_requests)

# occ4d_add_test(name [SERIAL] SOURCES a.cpp ... LIBS lib ... [LABELS l ...] [ROOT_CASES filter]): one
# GoogleTest executable, its cases discovered into ctest. Labels say what a case needs beyond a
# normal user on a Debian machine with the setup script's packages, so that a packager or a
# developer can leave it out (`ctest -LE root`):
#   root   needs root (network namespaces, mounts); CI runs as root and runs them all
#   tools  runs programs of other projects on our output (pcl-tools, CloudCompare, octovis,
#          Chromium), installed by tools/setup-debian.sh
#   data   reads the real sequences in ../shared/data (OCC4D_REAL_DATA_DIR, OCC4D_PANDASET_DATA_DIR)
# ROOT_CASES: a gtest filter of the cases that alone need root; they get the label `root`.
# SERIAL: its cases run alone (RUN_SERIAL), for tests that load the whole machine.
function(occ4d_add_test name)
  cmake_parse_arguments(T "SERIAL" "ROOT_CASES" "SOURCES;LIBS;DEFINITIONS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE GTest::gtest_main GTest::gmock ${T_LIBS})
  target_compile_definitions(${name} PRIVATE ${T_DEFINITIONS})
  occ4d_target_options(${name})
  set(_labels ${T_LABELS})
  if(name IN_LIST OCC4D_CONCURRENCY_TESTS)
    list(APPEND _labels concurrency)
  endif()
  # A list value inside PROPERTIES is escaped, or it would split into more key-value pairs.
  set(_props TIMEOUT 600)
  if(T_SERIAL)
    list(APPEND _props RUN_SERIAL TRUE)
  endif()
  if(_labels)
    string(REPLACE ";" "\\;" _escaped "${_labels}")
    list(APPEND _props LABELS "${_escaped}")
  endif()
  if(T_ROOT_CASES)
    set(_root_labels root ${_labels})
    string(REPLACE ";" "\\;" _root_escaped "${_root_labels}")
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${T_ROOT_CASES}" PROPERTIES ${_props})
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_FILTER "${T_ROOT_CASES}"
                         PROPERTIES TIMEOUT 600 LABELS "${_root_escaped}")
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${_props})
  endif()
endfunction()

occ4d_add_subdirectories(client dashboard export export_daemon forecast fuzz import integration
                         learned learned_planner metrics model_core netns package persist planner
                         python readme replay robustness ros2 security server_config server_core
                         server_daemon sim)
