# server/persist: snapshots of the server's state (the accepted forecast frames still inside
# retention, each source's last stamp, the counters) written atomically and restored at start.
#   occ4d_snapshot  the file format and atomic file I/O (no DDS, no server)
#   occ4d_persist   the daemon side: records fused frames, snapshots on a thread, restores;
#                   and the hot-standby failover group (failover.hpp)
add_library(occ4d_snapshot STATIC src/snapshot.cpp src/snapshot_file.cpp src/crc32.cpp)
target_include_directories(occ4d_snapshot PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(occ4d_snapshot PUBLIC occ4d::model_core)
occ4d_target_options(occ4d_snapshot)

add_library(occ4d_persist STATIC src/persistence.cpp src/failover.cpp src/extensions.cpp)
target_link_libraries(occ4d_persist PUBLIC occ4d_snapshot occ4d_server_daemon spdlog::spdlog Threads::Threads)
occ4d_target_options(occ4d_persist)
