occ4d_add_test(test_forecast
  SOURCES test_motion.cpp test_kinematic.cpp test_kinematic_steps.cpp test_action.cpp test_learned.cpp
    test_learned_decode.cpp
  LIBS occ4d::forecast)
# The named steps' internal headers (model/forecast/src/kinematic_*.hpp, learned_decode.hpp).
target_include_directories(test_forecast PRIVATE ${PROJECT_SOURCE_DIR}/model/forecast/src)
