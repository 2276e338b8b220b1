# Export round trips (PCD, PLY, .bt, .ot), PCL's own tools on our files, safe export paths;
# renders, GIF and AVI.
find_program(OCC4D_PCL_PCD2PLY pcl_pcd2ply)
find_program(OCC4D_PCL_PLY2PCD pcl_ply2pcd)

occ4d_add_test(test_export
  SOURCES test_pcd_ply.cpp test_octomap.cpp test_export_path.cpp test_export_layers.cpp test_pcl_tools.cpp
  LIBS occ4d::export ${OCTOMAP_LIBRARIES}
  DEFINITIONS OCC4D_PCL_PCD2PLY="${OCC4D_PCL_PCD2PLY}" OCC4D_PCL_PLY2PCD="${OCC4D_PCL_PLY2PCD}")
target_include_directories(test_export SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})

# The tools EXPORT.md names, run on our files: CloudCompare (binary and ascii PLY, all scalar
# fields), octomap-tools' convert_octree and compare_octrees (.bt and .ot) and octovis (loads the
# .ot headless), all from Debian (tools/setup-debian.sh).
find_program(OCC4D_CLOUDCOMPARE CloudCompare)
find_program(OCC4D_COMPARE_OCTREES compare_octrees)
find_program(OCC4D_OCTOVIS octovis)
occ4d_add_test(test_export_tools
  SOURCES test_cloudcompare.cpp test_octomap_tools.cpp
  LABELS tools
  LIBS occ4d::export
  DEFINITIONS OCC4D_CLOUDCOMPARE="${OCC4D_CLOUDCOMPARE}" OCC4D_COMPARE_OCTREES="${OCC4D_COMPARE_OCTREES}"
              OCC4D_OCTOVIS="${OCC4D_OCTOVIS}")

occ4d_add_test(test_render
  SOURCES test_render.cpp test_gif.cpp
  LIBS occ4d::render)

# PNG and GIF renders opened by a decoder we did not write: Pillow (python3-pil, setup-debian.sh).
occ4d_add_test(test_image_tools
  SOURCES test_image_tools.cpp
  LABELS tools
  LIBS occ4d::render occ4d::export
  DEFINITIONS OCC4D_PYTHON="${PYTHON_EXECUTABLE}" OCC4D_PILLOW_CHECK="${CMAKE_CURRENT_SOURCE_DIR}/pillow_check.py")

# The standalone tool, run as a subprocess on files we export (tools/ is configured before tests/).
if(TARGET occ4d-render)
  occ4d_add_test(test_render_tool
    SOURCES test_render_tool.cpp
    LIBS occ4d::export occ4d::render
    DEFINITIONS OCC4D_RENDER_TOOL="$<TARGET_FILE:occ4d-render>")
  add_dependencies(test_render_tool occ4d-render)
endif()

# The dashboard of a running occ4d-server: layer counts (DDS domain 194), every layer drawn (203),
# /metrics latencies, refusals, data age and offsets (202), also read by prometheus_client
# (python3-prometheus-client, tools/setup-debian.sh).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB_COUNTS_TEST REQUIRED IMPORTED_TARGET cpp-httplib)
occ4d_add_test(test_dashboard_counts
  SOURCES test_dashboard_counts.cpp
  LIBS occ4d::client PkgConfig::CPPHTTPLIB_COUNTS_TEST Threads::Threads nlohmann_json::nlohmann_json
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>" OCC4D_PYTHON="${PYTHON_EXECUTABLE}"
              OCC4D_PROMETHEUS_CLIENT_CHECK="${CMAKE_CURRENT_SOURCE_DIR}/prometheus_client_check.py")
target_include_directories(test_dashboard_counts PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
add_dependencies(test_dashboard_counts occ4d-server)
