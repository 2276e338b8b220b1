# The installable CMake package, in components:
#   find_package(occ4d 0.1 REQUIRED)                               # occ4d::client (the default)
#   find_package(occ4d 0.1 REQUIRED COMPONENTS planner forecast map metrics)
# occ4dConfig.cmake.in finds each component's dependencies and includes its targets:
#   client    occ4d::client     the DDS client library (occ4d::transport, occ4d::msgs link-only)
#   metrics   occ4d::metrics    the paper's forecasting and planning metrics
#   forecast  occ4d::forecast   the action-conditioned forecasters (OpenCV dnn inside)
#   planner   occ4d::planner    sampler, occupancy cost and learned scorer (OpenCV dnn inside)
#   map       occ4d::map        the time-layered OctoMap store (server/core: OctoMap, TBB)
# and every one brings occ4d::model_core (grid, classes, frames, validation).
#
# The libraries are static: a component's PRIVATE dependencies (OpenCV, TBB, Cyclone DDS) are
# link-only dependencies of its export, found again by the config file. Only public headers are
# installed (DDS stays behind the client's PIMPL). Everything goes into the `occ4d_dev` install
# component so that the package test can install just this into a fresh prefix.
include(CMakePackageConfigHelpers)

set(OCC4D_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/occ4d)

# occ4d_install_component(NAME TARGETS t ... [EXPORT_NAMES n ...] HEADERS dir ...): one export
# set per component, its headers, and its targets under the occ4d:: names given.
function(occ4d_install_component name)
  cmake_parse_arguments(C "" "" "TARGETS;EXPORT_NAMES;HEADERS" ${ARGN})
  foreach(_target _export IN ZIP_LISTS C_TARGETS C_EXPORT_NAMES)
    set_target_properties(${_target} PROPERTIES EXPORT_NAME ${_export})
  endforeach()
  install(TARGETS ${C_TARGETS}
          EXPORT occ4d-${name}-targets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT occ4d_dev
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT occ4d_dev
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY ${C_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT occ4d_dev
          FILES_MATCHING PATTERN "*.hpp")
  install(EXPORT occ4d-${name}-targets NAMESPACE occ4d:: DESTINATION ${OCC4D_INSTALL_CMAKEDIR}
          COMPONENT occ4d_dev)
endfunction()

occ4d_install_component(core TARGETS occ4d_model_core EXPORT_NAMES model_core
                        HEADERS ${PROJECT_SOURCE_DIR}/model/core/include/occ4d)
occ4d_install_component(client TARGETS occ4d_client occ4d_transport occ4d_msgs EXPORT_NAMES client transport msgs
                        HEADERS ${PROJECT_SOURCE_DIR}/client/include/occ4d)
occ4d_install_component(metrics TARGETS occ4d_metrics EXPORT_NAMES metrics
                        HEADERS ${PROJECT_SOURCE_DIR}/model/metrics/include/occ4d)
occ4d_install_component(forecast TARGETS occ4d_forecast EXPORT_NAMES forecast
                        HEADERS ${PROJECT_SOURCE_DIR}/model/forecast/include/occ4d)
occ4d_install_component(planner TARGETS occ4d_planner EXPORT_NAMES planner
                        HEADERS ${PROJECT_SOURCE_DIR}/model/planner/include/occ4d)
occ4d_install_component(map TARGETS occ4d_server_core EXPORT_NAMES map
                        HEADERS ${PROJECT_SOURCE_DIR}/server/core/include/occ4d)

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/occ4dConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/occ4dConfig.cmake
                              INSTALL_DESTINATION ${OCC4D_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/occ4dConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/occ4dConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/occ4dConfigVersion.cmake
        DESTINATION ${OCC4D_INSTALL_CMAKEDIR} COMPONENT occ4d_dev)
