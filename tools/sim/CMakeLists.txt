# occ4d::sim    scene generator, Cam4DOcc-style sequences, observation model (pure: no files)
# occ4d::simio  the sequence directory format: .npy/.npz writer and reader, JSON manifest
# occ4d-sim     thin CLI over both
# occ4d-sim-stats  observation and traffic statistics of sets, simulated and real, side by side
add_library(occ4d_sim
  src/scene.cpp
  src/observation.cpp
  src/raycast.cpp
  src/sequence.cpp
  src/live_drive.cpp)
add_library(occ4d::sim ALIAS occ4d_sim)
target_include_directories(occ4d_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(occ4d_sim PUBLIC occ4d::model_core Eigen3::Eigen)
occ4d_target_options(occ4d_sim)

add_library(occ4d_simio
  src/npy.cpp
  src/sequence_io.cpp)
add_library(occ4d::simio ALIAS occ4d_simio)
target_link_libraries(occ4d_simio PUBLIC occ4d_sim PRIVATE nlohmann_json::nlohmann_json)
occ4d_target_options(occ4d_simio)

add_executable(occ4d-sim sim_main.cpp)
target_link_libraries(occ4d-sim PRIVATE occ4d_sim occ4d_simio occ4d_client CLI11::CLI11 nlohmann_json::nlohmann_json
                                Threads::Threads)
occ4d_target_options(occ4d-sim)
install(TARGETS occ4d-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Simulated and real sets side by side: points per object by range, observed voxels per frame.
add_executable(occ4d-sim-stats stats_main.cpp)
target_link_libraries(occ4d-sim-stats PRIVATE occ4d_sim occ4d_simio CLI11::CLI11)
occ4d_target_options(occ4d-sim-stats)
install(TARGETS occ4d-sim-stats RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
