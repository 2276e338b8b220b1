#pragma once
// The daemon side of ROS 2 output: with `ros2.enabled`, after each fused frame (checked on the
// main loop's tick, ~5 Hz; frames fused in between are covered by the newest state) the newest
// layer and the next `ros2.layers - 1` future layers go out as PointCloud2 (point_cloud.hpp).
// A server part like the others (server_extensions.hpp), in its own library (occ4d_ros2_extension).

#include <memory>

#include "server_extensions.hpp"

namespace occ4d::server {

/// Nothing unless ros2.enabled; its start fails (and stops the daemon) when the writers cannot be made.
StatusOr<std::unique_ptr<ServerExtension>> makeRos2Extension(Occ4dServer& server);

}  // namespace occ4d::server
