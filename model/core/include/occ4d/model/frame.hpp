#pragma once
// Frames of voxel occupancy: what perception observed, and what a world model forecasts.
// Voxels are sparse: only occupied ones are listed; every other observed cell of the grid is free,
// and cells outside the observed mask (when a frame carries one) are unobserved, hence unknown.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/model/grid.hpp"

namespace occ4d {

/// One occupied voxel of a frame.
struct VoxelReport {
  uint32_t index = 0;        ///< linear index in the frame's GridSpec
  uint8_t cls = 0;           ///< semantic class 1..16 (0 = free is not reported)
  float probability = 1.0f;  ///< P(occupied) in [0, 1]
  /// Backward centripetal flow (m, ego frame of the frame): from this voxel at t to its
  /// instance's centre at t - dt; at an instance's first frame, to its own centre.
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();
};

/// Occupancy at one time in the ego frame of the frame that carries it.
struct OccupancyGrid {
  std::vector<VoxelReport> voxels;
  /// P(occupied) the producer assigns to covered voxels it does not list.
  float free_probability = 0.1f;
  /// Which cells were observed, bit-packed by linear index (bit i % 8 of byte i / 8, LSB first;
  /// ceil(voxelCount / 8) bytes). Empty: the whole grid is covered, as a world model's forecast
  /// predicts every cell. A sensor observation covers only what its rays reached (docs/DESIGN.md
  /// "Time layers"): cells outside the mask are unobserved and must answer unknown. Listed
  /// (occupied) voxels count as observed whatever the mask says.
  std::vector<uint8_t> observed_mask;

  bool coversWholeGrid() const { return observed_mask.empty(); }
  /// Whether cell `index` was observed; callers check the mask size (validation does) first.
  bool observed(uint32_t index) const {
    return observed_mask.empty() || ((observed_mask[index >> 3] >> (index & 7u)) & 1u) != 0;
  }
};

/// One observed timestep (from perception or the simulator's observation model).
struct ObservedFrame {
  double stamp = 0.0;  ///< s
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();
  GridSpec grid;
  OccupancyGrid occupancy;
};

/// A forecast issued at `stamp`: step j describes absolute time stamp + j * dt,
/// each in the ego frame at `stamp` (T_world_ego), so all steps share one pose and grid.
struct ForecastStep {
  uint32_t j = 0;
  OccupancyGrid occupancy;
};

struct ForecastFrame {
  std::string source_id;  ///< who produced it; time must not go backwards per source
  uint64_t sequence = 0;  ///< per-source counter
  double stamp = 0.0;     ///< issue time t0 (s)
  double dt = 0.5;        ///< step spacing (s)
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();
  GridSpec grid;
  std::vector<ForecastStep> steps;  ///< j = 0..f in order

  size_t totalVoxels() const {
    size_t n = 0;
    for (const auto& s : steps) n += s.occupancy.voxels.size();
    return n;
  }
};

}  // namespace occ4d
