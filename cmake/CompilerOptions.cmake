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

# Adds the named sub-folders of the current source dir, in the order given (a folder's targets
# exist for the folders after it), and stops the configure when a sub-folder with a
# CMakeLists.txt is not named: a new component is listed where its parent says what it holds,
# and is never left out of a build unnoticed.
function(occ4d_add_subdirectories)
  foreach(_child ${ARGN})
    if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_child}/CMakeLists.txt)
      message(FATAL_ERROR "occ4d: ${CMAKE_CURRENT_SOURCE_DIR}/${_child} has no CMakeLists.txt")
    endif()
    add_subdirectory(${_child})
  endforeach()
  file(GLOB _present RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
  foreach(_file ${_present})
    get_filename_component(_dir ${_file} DIRECTORY)
    if(NOT _dir IN_LIST ARGN)
      file(RELATIVE_PATH _here ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
      message(FATAL_ERROR "occ4d: ${_here}/${_dir} has a CMakeLists.txt but is not listed in "
                          "${_here}/CMakeLists.txt (occ4d_add_subdirectories): add it there")
    endif()
  endforeach()
endfunction()
