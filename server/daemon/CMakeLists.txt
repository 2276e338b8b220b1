find_package(CLI11 REQUIRED)
add_library(occ4d_server_daemon STATIC
  server.cpp stats.cpp work_queue.cpp request_validation.cpp cancel_book.cpp
  endpoints.cpp endpoints_query.cpp query_service.cpp endpoints_plan.cpp plan_service.cpp endpoints_export.cpp endpoints_render.cpp export_service.cpp export_shared.cpp
  server_extensions.cpp forecast_runner.cpp auto_export.cpp dashboard_extension.cpp)
target_include_directories(occ4d_server_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(occ4d_server_daemon PUBLIC occ4d::server_core occ4d::server_config occ4d::transport occ4d_forecast occ4d_planner occ4d_export occ4d_render occ4d_dashboard spdlog::spdlog Threads::Threads)
target_compile_definitions(occ4d_server_daemon PUBLIC OCC4D_VERSION="${PROJECT_VERSION}")
occ4d_target_options(occ4d_server_daemon)

add_executable(occ4d-server main.cpp)
target_link_libraries(occ4d-server PRIVATE occ4d_server_daemon occ4d_persist CLI11::CLI11)
occ4d_target_options(occ4d-server)
install(TARGETS occ4d-server RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
