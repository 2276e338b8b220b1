# One place for compiler settings; every occ4d target calls occ4d_target_options().
function(occ4d_target_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
  if(OCC4D_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(OCC4D_SANITIZE)
    string(REPLACE ";" "," _san "${OCC4D_SANITIZE}")
    target_compile_options(${target} PRIVATE -fsanitize=${_san} -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=${_san})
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
