# server/config/: ServerConfig (every key of occ4d-server's YAML and --set, with its defaults,
# checks and the docs/CONFIGURATION.md table) -> occ4d::server_config. Apart from server/core because checking
# it needs the planner (plan_sampler) and the forecaster (learned_model); no DDS.
add_library(occ4d_server_config src/config.cpp)
add_library(occ4d::server_config ALIAS occ4d_server_config)
target_include_directories(occ4d_server_config PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(occ4d_server_config PUBLIC occ4d::server_core PRIVATE occ4d::planner occ4d::forecast yaml-cpp)
occ4d_target_options(occ4d_server_config)
