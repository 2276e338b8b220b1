# occ4d-plan-eval: the planner (model/planner) on oracle or forecast BEV layers of simulated sequences
# (tools/sim) or of a sequence set on disk (--gt), scored with the paper's planning metrics (model/metrics) beside a
# constant-velocity-straight baseline and the paper's Table 4.
add_library(occ4d_plan_sources STATIC plan_sources.cpp)
target_include_directories(occ4d_plan_sources PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(occ4d_plan_sources PUBLIC occ4d::planner occ4d::forecast occ4d_metrics occ4d_sim occ4d_simio)
occ4d_target_options(occ4d_plan_sources)
add_executable(occ4d-plan-eval main.cpp)
target_link_libraries(occ4d-plan-eval PRIVATE occ4d_plan_sources occ4d::planner occ4d::forecast occ4d_tool_common
                                              occ4d_metrics occ4d_sim occ4d_simio CLI11::CLI11)
occ4d_target_options(occ4d-plan-eval)
install(TARGETS occ4d-plan-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# occ4d-plan-data: the learned planner's training data (model/learned_planner/train.py): a
# developer's tool, installed only with OCC4D_INSTALL_DEVELOPER_TOOLS.
add_executable(occ4d-plan-data plan_data_main.cpp)
target_link_libraries(occ4d-plan-data PRIVATE occ4d_plan_sources CLI11::CLI11)
occ4d_target_options(occ4d-plan-data)
if(OCC4D_INSTALL_DEVELOPER_TOOLS)
  install(TARGETS occ4d-plan-data RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
