#pragma once
// Pieces of the observation model shared by its two renderers: the voxel model
// (observation.cpp) and the ray-cast one (raycast.cpp). Not part of occ4d::sim's interface.

#include <vector>

#include "occ4d/sim/observation.hpp"

namespace occ4d::sim {

/// Flat classes: the ground (driveable surface, other flat, sidewalk, terrain).
bool isGroundClass(int c);
/// Height of a ground class's surface above the road (the sidewalk's kerb; 0 for the others).
double groundSurfaceOffset(int c);
/// The flow of voxel `idx` (`flows` sorted by index); zero for a voxel without one.
Eigen::Vector3f flowOf(const std::vector<MovableFlow>& flows, uint32_t idx);
/// Gaussian noise of sd `sd` per axis, drawn x, y, z in turn; zero (no draws) when sd is 0.
Eigen::Vector3f flowNoise(double sd, Rng& rng);
/// False positives: about false_positive_rate ghost returns per `seen` voxel, a little above the
/// ground within range, of a random class; sorted by index.
std::vector<ObservedVoxel> ghostReturns(const GridSpec& grid, const Eigen::Vector3f& sensor, float ground_z,
                                        const ObservationParams& params, size_t seen, Rng& rng);
/// `returns` and `ghosts` (both sorted by index) merged by index: ghosts only where nothing is.
std::vector<ObservedVoxel> mergeGhosts(const std::vector<ObservedVoxel>& returns,
                                       const std::vector<ObservedVoxel>& ghosts,
                                       const std::vector<SemanticVoxel>& semantics);
/// The ray-cast sweep of a sensor that castsRays() (raycast.cpp).
Sweep rayCastSweep(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                   const std::vector<MovableFlow>& flows, const Eigen::Vector3f& sensor, float ground_z,
                   const ObservationParams& params, Rng& rng);

}  // namespace occ4d::sim
