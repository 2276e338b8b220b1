find_package(GTest REQUIRED)
include(GoogleTest)

# occ4d_add_test(name SOURCES a.cpp ... LIBS lib ...): one GoogleTest executable, its cases
# discovered into ctest.
function(occ4d_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;DEFINITIONS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE GTest::gtest_main GTest::gmock ${T_LIBS})
  target_compile_definitions(${name} PRIVATE ${T_DEFINITIONS})
  occ4d_target_options(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

occ4d_add_component_dirs()
