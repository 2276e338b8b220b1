occ4d_add_test(test_server_config
  SOURCES test_config.cpp
  LIBS occ4d::server_config occ4d::planner occ4d::forecast
  DEFINITIONS OCC4D_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
