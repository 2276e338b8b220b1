occ4d_add_test(test_metrics SOURCES test_occupancy.cpp test_vpq.cpp test_planning.cpp LIBS occ4d::metrics)
