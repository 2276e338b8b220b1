# cmake -DREADME=README.md -DCONSUMER=tests/package/consumer/CMakeLists.txt -P this: every
# find_package / add_executable / target_link_libraries line the package test's consumer builds
# with must appear in the README, so that what users copy is what ctest builds.
file(STRINGS ${CONSUMER} _lines REGEX "^(find_package|add_executable|target_link_libraries)\\(")
file(READ ${README} _readme)
list(LENGTH _lines _count)
if(_count LESS 3)
  message(FATAL_ERROR "${CONSUMER}: expected its find_package, add_executable and target_link_libraries lines")
endif()
foreach(_line IN LISTS _lines)
  string(REPLACE "occ4d_consumer" "my_app" _line "${_line}")
  string(FIND "${_readme}" "${_line}" _at)
  if(_at EQUAL -1)
    message(FATAL_ERROR "README.md lacks the consumer line: ${_line}")
  endif()
endforeach()
message(STATUS "README.md shows the ${_count} CMake lines of ${CONSUMER}")
