#pragma once
// The daemon side of ROS 2 output (docs/PROTOCOL.md "ROS 2 output"): with `ros2.enabled`, every
// 1 / ros2.rate_hz seconds (checked on the main loop's tick, ~5 Hz) the layers that changed since
// they were last sent -- the newest layer and the next `ros2.layers - 1` future ones as
// PointCloud2 (optionally downsampled), their Octomaps (`ros2.octomap`), the OccupancyGrid of the
// present and of `ros2.grid_t` (`ros2.grid`) -- go out, with TF occ4d_world -> occ4d_ego on rt/tf
// when the present moved. A topic on which a reader matched gets its current sample again on the
// tick that notices it and once more a period later, so volatile readers that join late (RViz2's
// default) get the current layers within one period. A server part like the others
// (server_extensions.hpp), in its own library (occ4d_ros2_extension).

#include <memory>

#include "server_extensions.hpp"

namespace occ4d::server {

/// Nothing unless ros2.enabled; its start fails (and stops the daemon) when the writers cannot be made.
StatusOr<std::unique_ptr<ServerExtension>> makeRos2Extension(Occ4dServer& server);

}  // namespace occ4d::server
