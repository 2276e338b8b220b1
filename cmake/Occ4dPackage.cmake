# The installable CMake package: `find_package(occ4d 0.1 REQUIRED)` then
# `target_link_libraries(app PRIVATE occ4d::client)` (occ4dConfig.cmake.in finds Eigen, Cyclone
# DDS and Threads for it).
#
# occ4d_client is a static library: its PUBLIC dependency, the model core (headers and library),
# and its PRIVATE ones, the DDS transport and the idlc generated message types (link-only
# dependencies in the export), are installed with it. Only the client's and the model core's
# headers are installed (DDS stays behind the client's PIMPL). Everything goes into the
# `occ4d_dev` component so that the package test can install just this into a fresh prefix.
include(CMakePackageConfigHelpers)

set(OCC4D_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/occ4d)

# Exported as occ4d::client, occ4d::transport, occ4d::msgs, occ4d::model_core (the build tree's aliases).
set_target_properties(occ4d_client PROPERTIES EXPORT_NAME client)
set_target_properties(occ4d_transport PROPERTIES EXPORT_NAME transport)
set_target_properties(occ4d_msgs PROPERTIES EXPORT_NAME msgs)
set_target_properties(occ4d_model_core PROPERTIES EXPORT_NAME model_core)
install(TARGETS occ4d_client occ4d_transport occ4d_msgs occ4d_model_core
        EXPORT occ4dTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT occ4d_dev
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT occ4d_dev
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/client/include/occ4d ${PROJECT_SOURCE_DIR}/model/core/include/occ4d
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT occ4d_dev
        FILES_MATCHING PATTERN "*.hpp")
install(EXPORT occ4dTargets NAMESPACE occ4d:: DESTINATION ${OCC4D_INSTALL_CMAKEDIR} COMPONENT occ4d_dev)

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/occ4dConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/occ4dConfig.cmake
                              INSTALL_DESTINATION ${OCC4D_INSTALL_CMAKEDIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/occ4dConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/occ4dConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/occ4dConfigVersion.cmake
        DESTINATION ${OCC4D_INSTALL_CMAKEDIR} COMPONENT occ4d_dev)
