occ4d_add_test(test_planner
  SOURCES test_fresnel.cpp test_sampler.cpp test_bev.cpp test_cost_terms.cpp test_reference.cpp test_planner.cpp
  LIBS occ4d::planner)
# test_fresnel reaches the planner's internal Fresnel integrals.
target_include_directories(test_planner PRIVATE ${PROJECT_SOURCE_DIR}/model/planner/src)
