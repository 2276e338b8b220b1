#pragma once
// Instances of one observed frame: movable voxels grouped by where their backward centripetal
// flow points (every voxel of an instance points at the same centre at t - dt, Cam4DOcc /
// Drive-OccWorld), clustered on a bird's-eye grid of those centres. Voxels without flow vote with
// their own position, so the same clustering falls back to connected components of the voxels.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "occ4d/model/frame.hpp"

namespace occ4d::forecast {

/// A movable voxel of a frame, in that frame's ego frame.
struct MovableVoxel {
  Eigen::Vector3f p_ego = Eigen::Vector3f::Zero();  ///< voxel centre
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();
  float probability = 1.0f;
  uint8_t cls = 0;
};

struct FrameInstance {
  int cls = 0;                                           ///< majority class
  Eigen::Vector3d centre_ego = Eigen::Vector3d::Zero();  ///< mean of its voxels
  Eigen::Vector3d vote_ego = Eigen::Vector3d::Zero();    ///< mean of voxel + flow: centre at t - dt
  bool has_flow = false;                                 ///< most of its voxels carry a non-zero flow
  uint32_t begin = 0, end = 0;                           ///< its voxels: FrameInstances::voxels[begin, end)
};

struct FrameInstances {
  std::vector<MovableVoxel> voxels;  ///< grouped by instance
  std::vector<FrameInstance> instances;
};

struct InstanceParams {
  /// Bird's-eye cell (m) on which flow votes are clustered; raised to just above the voxel's xy
  /// size so that voxels without flow still form connected clusters.
  double vote_cell_m = 0.5;
};

/// Groups the movable voxels of `frame` into instances.
FrameInstances extractInstances(const ObservedFrame& frame, const InstanceParams& params);

/// Cam4DOcc's inflated GMO format from a frame's movable voxels: each instance (grouped as above)
/// becomes every cell of its oriented bounding box (xy principal axis, z extent), with the
/// instance's mean probability and majority class, and flow to the instance's flow centre.
/// Static voxels are not returned. Output cells are unique.
std::vector<VoxelReport> fillInstanceBoxes(const ObservedFrame& frame, const InstanceParams& params);

}  // namespace occ4d::forecast
