occ4d_add_test(test_model_core SOURCES test_grid.cpp test_fusion.cpp test_validation.cpp test_limits_reference.cpp test_reply_status.cpp
  LIBS occ4d::model_core DEFINITIONS OCC4D_PROTOCOL_DOC="${PROJECT_SOURCE_DIR}/docs/PROTOCOL.md")
