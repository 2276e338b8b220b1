# One place for compiler settings; every occ4d target calls occ4d_target_options().
#
# OCC4D_SANITIZE ("address;undefined", "thread"): tools/test.sh builds a second and a third tree
# with them. Undefined behaviour aborts (no recovery), so a test that hits it fails.
# OCC4D_FUZZ=ON (clang only): every occ4d target gets libFuzzer coverage plus ASan and UBSan, and
# tests/fuzz adds the fuzz targets.
option(OCC4D_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)

function(occ4d_target_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(OCC4D_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  set(_sanitizers ${OCC4D_SANITIZE})
  if(OCC4D_FUZZ)
    list(APPEND _sanitizers address undefined)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
  list(REMOVE_DUPLICATES _sanitizers)
  if(_sanitizers)
    string(REPLACE ";" "," _san "${_sanitizers}")
    target_compile_options(${target} PRIVATE -fsanitize=${_san} -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=${_san})
    if("undefined" IN_LIST _sanitizers)
      target_compile_options(${target} PRIVATE -fno-sanitize-recover=undefined)
    endif()
  endif()
endfunction()

# Adds every sub-folder of the current source dir that has a CMakeLists.txt, so that
# components (model/planner, tools/sim, tests/metrics ...) plug in without editing a shared list.
function(occ4d_add_component_dirs)
  file(GLOB _children RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
  list(SORT _children)
  file(RELATIVE_PATH _here ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  foreach(_child ${_children})
    # OCC4D_SKIP_COMPONENTS (e.g. "tools/sim;model/metrics") leaves components out of a build:
    # handy while one is half-written.
    if("${_here}/${_child}" IN_LIST OCC4D_SKIP_COMPONENTS)
      message(STATUS "occ4d: skipping ${_here}/${_child}")
      continue()
    endif()
    if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${_child} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_child}/CMakeLists.txt)
      add_subdirectory(${_child})
    endif()
  endforeach()
endfunction()
