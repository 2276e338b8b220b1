# occ4d-forecast-eval: model/forecast on simulated sequences -> predictions occ4d-eval can score
# (and, with occ4d_evaluation from tools/eval, scores them itself with --score).
add_executable(occ4d-forecast-eval main.cpp)
target_link_libraries(occ4d-forecast-eval PRIVATE occ4d::forecast occ4d_tool_common occ4d_sim occ4d_simio
                                                  occ4d_evaluation CLI11::CLI11)
occ4d_target_options(occ4d-forecast-eval)
install(TARGETS occ4d-forecast-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
