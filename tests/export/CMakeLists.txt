# Export round trips (PCD, PLY, .bt, .ot), PCL's own tools on our files, safe export paths;
# renders, GIF and AVI.
find_program(OCC4D_PCL_PCD2PLY pcl_pcd2ply)
find_program(OCC4D_PCL_PLY2PCD pcl_ply2pcd)

occ4d_add_test(test_export
  SOURCES test_pcd_ply.cpp test_octomap.cpp test_export_path.cpp test_export_layers.cpp test_pcl_tools.cpp
  LIBS occ4d::export ${OCTOMAP_LIBRARIES}
  DEFINITIONS OCC4D_PCL_PCD2PLY="${OCC4D_PCL_PCD2PLY}" OCC4D_PCL_PLY2PCD="${OCC4D_PCL_PLY2PCD}")
target_include_directories(test_export SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})

occ4d_add_test(test_render
  SOURCES test_render.cpp test_gif.cpp
  LIBS occ4d::render)

# The standalone tool, run as a subprocess on files we export (tools/ is configured before tests/).
if(TARGET occ4d-render)
  occ4d_add_test(test_render_tool
    SOURCES test_render_tool.cpp
    LIBS occ4d::export occ4d::render
    DEFINITIONS OCC4D_RENDER_TOOL="$<TARGET_FILE:occ4d-render>")
  add_dependencies(test_render_tool occ4d-render)
endif()
