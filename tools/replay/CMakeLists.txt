# occ4d_replay  which frames of a sequence set to publish, in what order, at what stamps (no DDS)
# occ4d-replay  thin CLI: publishes them to occ4d-server through occ4d::client::FramePublisher
add_library(occ4d_replay src/schedule.cpp src/probes.cpp)
target_include_directories(occ4d_replay PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(occ4d_replay PUBLIC occ4d_sim occ4d_simio)
occ4d_target_options(occ4d_replay)

add_executable(occ4d-replay replay_main.cpp)
target_link_libraries(occ4d-replay PRIVATE occ4d_replay occ4d::client CLI11::CLI11 nlohmann_json::nlohmann_json)
occ4d_target_options(occ4d-replay)
install(TARGETS occ4d-replay RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
