occ4d_add_test(test_model_core SOURCES test_grid.cpp test_fusion.cpp test_validation.cpp LIBS occ4d::model_core)
