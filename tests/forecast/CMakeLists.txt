occ4d_add_test(test_forecast
  SOURCES test_motion.cpp test_kinematic.cpp test_action.cpp test_learned.cpp
  LIBS occ4d::forecast)
