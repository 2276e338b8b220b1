# occ4d_import   reading occ4d's import format (a LiDAR sequence with per-point classes and tracked
#                boxes) and turning it into sequence sets in the simulator's format; pure but for
#                reading the input files
# occ4d-import   thin CLI over it (docs/IMPORT.md); PandaSet scenes go through
#                pandaset_to_occ4d.py (pickled pandas DataFrames), run with the Python found here
add_library(occ4d_import
  src/input.cpp
  src/importer.cpp
  src/raycast.cpp
  src/pandaset.cpp)
add_library(occ4d::import ALIAS occ4d_import)
# PandaSet's pickles need Debian's python3 with python3-pandas (tools/setup-debian.sh), not
# whatever python3 comes first on PATH.
# The project's interpreter (top-level CMakeLists.txt); OCC4D_PYTHON3 overrides it for this tool.
set(OCC4D_PYTHON3 "${PYTHON_EXECUTABLE}" CACHE FILEPATH
    "Python 3 with pandas, for reading PandaSet (occ4d-import --format pandaset)")
if(NOT OCC4D_PYTHON3)
  set(OCC4D_PYTHON3 python3)
  message(STATUS "occ4d-import: no python3 found; PandaSet input will ask for python3 with python3-pandas")
endif()
set(OCC4D_PANDASET_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/pandaset_to_occ4d.py
    CACHE INTERNAL "the PandaSet converter (tests/import)")
set_source_files_properties(src/pandaset.cpp PROPERTIES COMPILE_DEFINITIONS
  "OCC4D_PYTHON3=\"${OCC4D_PYTHON3}\";OCC4D_PANDASET_SCRIPT_SOURCE=\"${OCC4D_PANDASET_SCRIPT}\"")
target_include_directories(occ4d_import PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(occ4d_import PUBLIC occ4d_sim occ4d::model_core Eigen3::Eigen
                                   PRIVATE occ4d_simio nlohmann_json::nlohmann_json)
occ4d_target_options(occ4d_import)
add_executable(occ4d-import import_main.cpp)
target_link_libraries(occ4d-import PRIVATE occ4d_import occ4d_sim occ4d_simio CLI11::CLI11 nlohmann_json::nlohmann_json)
occ4d_target_options(occ4d-import)
install(TARGETS occ4d-import RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS pandaset_to_occ4d.py DESTINATION ${CMAKE_INSTALL_DATADIR}/occ4d)
