# The server and its request endpoints without export, render and the dashboard (PCL, OpenCV):
# what occ4d_server_daemon builds on, and what the fuzz targets link (tests/fuzz), so this list
# exists once.
add_library(occ4d_server_endpoints STATIC
  server.cpp frame_inbox.cpp stats.cpp work_queue.cpp thread_setup.cpp request_validation.cpp cancel_book.cpp
  endpoints_query.cpp query_service.cpp endpoints_plan.cpp plan_service.cpp forecast_runner.cpp)
target_include_directories(occ4d_server_endpoints PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(occ4d_server_endpoints PUBLIC occ4d::server_core occ4d::server_config occ4d::transport
                      occ4d_forecast occ4d_planner spdlog::spdlog Threads::Threads)
target_compile_definitions(occ4d_server_endpoints PUBLIC OCC4D_VERSION="${PROJECT_VERSION}")
occ4d_target_options(occ4d_server_endpoints)

# Everything of occ4d-server but main.cpp: export, render, auto-export, the dashboard and the
# registration of every endpoint (endpoints.cpp).
add_library(occ4d_server_daemon STATIC
  endpoints.cpp endpoints_export.cpp endpoints_render.cpp export_service.cpp export_shared.cpp
  server_extensions.cpp auto_export.cpp dashboard_extension.cpp)
target_link_libraries(occ4d_server_daemon PUBLIC occ4d_server_endpoints occ4d_export occ4d_render occ4d_dashboard)
occ4d_target_options(occ4d_server_daemon)

add_executable(occ4d-server main.cpp)
target_link_libraries(occ4d-server PRIVATE occ4d_server_daemon occ4d_persist occ4d_ros2_extension CLI11::CLI11)
occ4d_target_options(occ4d-server)
install(TARGETS occ4d-server RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
