occ4d_add_test(test_server_core
  SOURCES test_fusion_map.cpp test_queries.cpp test_resample.cpp test_unknown.cpp test_map_clock.cpp
  LIBS occ4d::server_core occ4d_box_scene
  DEFINITIONS OCC4D_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
