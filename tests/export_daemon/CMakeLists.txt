# Export, render, dashboard and auto-export of occ4d-server run as a process (its own DDS domains
# 121..125), with the occ4d CLI as a process and the export client library in the test.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB_EXPORT_TEST REQUIRED IMPORTED_TARGET cpp-httplib)

# octomap-tools (convert_octree, bt2vrml, compare_octrees) on the server's octrees: Debian's
# octomap-tools, installed by tools/setup-debian.sh; a missing tool fails the test and says so.
find_program(OCC4D_DAEMON_COMPARE_OCTREES compare_octrees)
occ4d_add_test(test_export_daemon
  SOURCES test_export_daemon.cpp
  LIBS occ4d::client occ4d::export occ4d_box_scene PkgConfig::CPPHTTPLIB_EXPORT_TEST nlohmann_json::nlohmann_json
       Threads::Threads ${OCTOMAP_LIBRARIES}
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_CLI_EXE="$<TARGET_FILE:occ4d>"
              OCC4D_COMPARE_OCTREES="${OCC4D_DAEMON_COMPARE_OCTREES}")
target_include_directories(test_export_daemon SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
add_dependencies(test_export_daemon occ4d-server occ4d)
