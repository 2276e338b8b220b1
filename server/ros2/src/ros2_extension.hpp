#pragma once
// The daemon side of ROS 2 output: with `ros2.enabled`, after each fused frame (checked on the
// main loop's tick, ~5 Hz; frames fused in between are covered by the newest state) the newest
// layer and the next `ros2.layers - 1` future layers go out as PointCloud2 (point_cloud.hpp).
// Compiled into occ4d_server_daemon by server/ros2/CMakeLists.txt.

#include <memory>
#include <vector>

#include "server_extensions.hpp"

namespace occ4d::server {

void addRos2Extension(Occ4dServer& server, std::vector<std::unique_ptr<ServerExtension>>& extensions);

}  // namespace occ4d::server
