occ4d_add_test(test_import_format
  SOURCES test_format.cpp
  LIBS occ4d::sim occ4d::simio nlohmann_json::nlohmann_json)
