# occ4d-forecast-eval: model/forecast on simulated sequences -> predictions occ4d-eval can score
# (and, with occ4d_evaluation from tools/eval, scores them itself with --score).
# tools/sim is configured after this folder, so its targets are linked by name (resolved at
# generate time) once its folder is known to exist.
if(TARGET occ4d_forecast AND TARGET CLI11::CLI11 AND EXISTS ${PROJECT_SOURCE_DIR}/tools/sim/CMakeLists.txt)
  add_executable(occ4d-forecast-eval main.cpp)
  target_link_libraries(occ4d-forecast-eval PRIVATE occ4d::forecast occ4d_tool_common occ4d_sim occ4d_simio CLI11::CLI11)
  if(TARGET occ4d_evaluation)
    target_link_libraries(occ4d-forecast-eval PRIVATE occ4d_evaluation)
    target_compile_definitions(occ4d-forecast-eval PRIVATE OCC4D_FORECAST_EVAL_SCORE)
  endif()
  occ4d_target_options(occ4d-forecast-eval)
  install(TARGETS occ4d-forecast-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
else()
  message(WARNING "occ4d-forecast-eval is not built: it needs occ4d_forecast, tools/sim and CLI11")
endif()
