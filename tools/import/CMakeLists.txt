# occ4d_import   reading occ4d's import format (a LiDAR sequence with per-point classes and tracked
#                boxes) and turning it into sequence sets in the simulator's format; pure but for
#                reading the input files
# occ4d-import   thin CLI over it (docs/IMPORT.md)
# tools/sim is configured after this folder, so its targets are linked by name (resolved at
# generate time) once its folder is known to exist.
if(EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  add_library(occ4d_import
    src/input.cpp
    src/importer.cpp
    src/raycast.cpp)
  add_library(occ4d::import ALIAS occ4d_import)
  target_include_directories(occ4d_import PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(occ4d_import PUBLIC occ4d_sim occ4d::model_core Eigen3::Eigen
                                     PRIVATE occ4d_simio nlohmann_json::nlohmann_json)
  occ4d_target_options(occ4d_import)
  if(TARGET CLI11::CLI11)
    add_executable(occ4d-import import_main.cpp)
    target_link_libraries(occ4d-import PRIVATE occ4d_import occ4d_sim occ4d_simio CLI11::CLI11 nlohmann_json::nlohmann_json)
    occ4d_target_options(occ4d-import)
    install(TARGETS occ4d-import RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  else()
    message(WARNING "CLI11 not found: occ4d-import is not built (apt-get install libcli11-dev)")
  endif()
endif()
