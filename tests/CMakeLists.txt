find_package(GTest REQUIRED)
include(GoogleTest)

# Suites whose cases exercise threads (server ingest/dispatch/worker threads, forecaster, cancels):
# labelled `concurrency`, which tools/test.sh runs under ThreadSanitizer.
set(OCC4D_CONCURRENCY_TESTS test_server_daemon test_integration test_isolation test_robustness_frames
                            test_hostile_requests)

# occ4d_add_test(name SOURCES a.cpp ... LIBS lib ...): one GoogleTest executable, its cases
# discovered into ctest.
function(occ4d_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;DEFINITIONS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE GTest::gtest_main GTest::gmock ${T_LIBS})
  target_compile_definitions(${name} PRIVATE ${T_DEFINITIONS})
  occ4d_target_options(${name})
  set(_props TIMEOUT 600)
  if(name IN_LIST OCC4D_CONCURRENCY_TESTS)
    list(APPEND _props LABELS concurrency)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${_props})
endfunction()

occ4d_add_component_dirs()
