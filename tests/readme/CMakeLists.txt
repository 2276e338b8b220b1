# The README's examples stay true: each ```cpp block of README.md is cut out at configure time
# and built as a program against occ4d::client (a renamed or changed API breaks the build, and so
# tools/test.sh), and ctest `readme_cmake_snippet` checks that the README shows the three CMake
# lines tests/package/consumer builds with. The programs are built, not run: they need a server
# (tests/package runs the same calls against one).
set(_readme ${PROJECT_SOURCE_DIR}/README.md)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_readme})
file(READ ${_readme} _text)
set(_open "```cpp\n")
set(_n 0)
while(TRUE)
  # string(FIND/SUBSTRING) on the whole text: C++ code is full of ';', which list commands split on.
  string(FIND "${_text}" "${_open}" _begin)
  if(_begin EQUAL -1)
    break()
  endif()
  string(LENGTH "${_open}" _len)
  math(EXPR _begin "${_begin} + ${_len}")
  string(SUBSTRING "${_text}" ${_begin} -1 _text)
  string(FIND "${_text}" "\n```" _end)
  if(_end EQUAL -1)
    message(FATAL_ERROR "README.md: a ```cpp block is not closed")
  endif()
  string(SUBSTRING "${_text}" 0 ${_end} _code)
  math(EXPR _n "${_n} + 1")
  set(_out ${CMAKE_CURRENT_BINARY_DIR}/readme_example_${_n}.cpp)
  file(WRITE ${_out}.tmp "// Cut out of README.md by tests/readme/CMakeLists.txt: edit the README.\n${_code}\n")
  configure_file(${_out}.tmp ${_out} COPYONLY)  # rewritten only when changed: no rebuild per configure
  add_executable(readme_example_${_n} ${_out})
  target_link_libraries(readme_example_${_n} PRIVATE occ4d::client)
  occ4d_target_options(readme_example_${_n})
  string(SUBSTRING "${_text}" ${_end} -1 _text)
endwhile()
if(_n LESS 2)
  message(FATAL_ERROR "README.md: expected the C++ client and ForecastFrame examples, found ${_n} ```cpp blocks")
endif()

add_test(NAME readme_cmake_snippet
         COMMAND ${CMAKE_COMMAND} -DREADME=${_readme}
                 -DCONSUMER=${PROJECT_SOURCE_DIR}/tests/package/consumer/CMakeLists.txt
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_cmake_snippet.cmake)
