#pragma once
// What one LiDAR sweep observed, as octomap_server's ray casting defines it: every cell a ray
// crosses between the sensor and its return is observed free, the cell of the return is observed
// occupied, and everything behind the return or out of reach stays unobserved.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "occ4d/model/grid.hpp"

namespace occ4d::import {

/// Marks (sets to 1) in `seen`, one byte per cell of `grid`, every cell whose box the segment
/// from `sensor` to `ret` (grid frame, m) passes through, the return's own cell included. The part
/// of the segment outside the grid is ignored (a return beyond the grid still clears the cells on
/// its way), so the sensor may sit outside the grid too. Amanatides-Woo traversal.
void castRay(const GridSpec& grid, const Eigen::Vector3d& sensor, const Eigen::Vector3d& ret,
             std::vector<uint8_t>& seen);

/// One byte per cell -> OccupancyGrid::observed_mask (bit i % 8 of byte i / 8, LSB first).
std::vector<uint8_t> packMask(const std::vector<uint8_t>& seen);

}  // namespace occ4d::import
