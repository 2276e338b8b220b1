#pragma once
// What perception would report at a past timestep: the ground truth seen from the ego's LiDAR.
//  - occlusion: a spherical depth buffer (azimuth x elevation bins) filled with every non-ground
//    voxel's angular footprint; a voxel is seen when it is no farther than the nearest surface in
//    its bin (plus one voxel). Ground (flat classes) is seen unless something stands in front,
//    but never occludes: it is seen at grazing angles from above.
//  - range limit (horizontal) and the sensor's elevation field of view;
//  - dropout, rising with range; false positives near the ground in seen free space;
//  - flow noise (Gaussian, per axis) on movable voxels; probabilities that fall with range.
//  - the sensor's scan rings on the ground (`sensor`): with a named LiDAR, a ground voxel is seen
//    only where one of its beams meets the ground plane inside the voxel (ring radius
//    h / tan(-elevation) for the sensor's height h above the ground), as a real sweep samples
//    the road in rings that thin out with range; `voxel` (the default) sees all of the ground.
//  - ray casting (`nuscenes32-rays`, `pandar64-rays`: castsRays()): instead of all the above
//    geometry, every beam of the sensor's preset is fired at every azimuth step and marched
//    through the voxelised truth (3D DDA); a ray returns from the first object voxel it enters
//    (or the ground surface where it goes below it), the cells it crossed before are observed
//    free, the rest of the grid is unobserved (Sweep::observed_mask). Range noise along the ray,
//    dropout per ray rising with range; flow noise, probabilities and false positives as above.
// Off (enabled = false) reports the ground truth exactly, with probability 1.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/grid.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/sim/rng.hpp"

namespace occ4d::sim {

struct SemanticVoxel {
  uint32_t index = 0;
  uint8_t label = 0;
};

struct ObservedVoxel {
  uint32_t index = 0;
  uint8_t cls = 0;
  float probability = 1.0f;
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();
  /// Rays that returned from this voxel (ray-cast sensors; 0 for the voxel model and ghosts).
  uint32_t returns = 0;
};

/// The sensors the observation model knows (lidarPreset): their beams, and how objects are seen.
enum class SensorModel : uint8_t {
  kVoxel,       ///< today's model: the whole ground is seen (no scan rings)
  kNuScenes32,  ///< nuScenes' LIDAR_TOP (Velodyne HDL-32E): 32 beams, +10.67 .. -30.67 deg, 1.33 deg apart
  kPandar64,    ///< PandaSet's Hesai Pandar64: 64 beams, +15 .. -25 deg, 0.167 deg apart near the horizon
  kNuScenes32Rays,  ///< the HDL-32E's rays cast against the scene (ray-cast observation)
  kPandar64Rays,    ///< the Pandar64's rays cast against the scene
};
/// "voxel", "nuscenes32", "pandar64", "nuscenes32-rays", "pandar64-rays" (or nullopt).
std::optional<SensorModel> sensorFromName(const std::string& name);
const char* sensorName(SensorModel s);
/// Every sensor's name, in enum order (for command-line checks).
std::vector<std::string> sensorNames();
/// The elevations (deg, descending) of the sensor's beams; empty for kVoxel.
std::vector<double> sensorBeamElevations(SensorModel s);
/// Whether the sensor's observations are ray cast (the -rays sensors).
bool castsRays(SensorModel s);

/// A spinning LiDAR: its beams and the azimuth step each beam fires at per revolution.
struct LidarPreset {
  std::vector<double> elevations_deg;  ///< one per beam, descending
  double azimuth_step_deg = 0.0;       ///< between two firings of a beam
  double rate_hz = 0.0;                ///< revolutions per second (the step depends on it)
  double min_range = 0.0;              ///< m: closer returns are dropped (the sensor's blind zone)
  double max_range = 0.0;              ///< m (3D): no return beyond
};
/// The preset of a named LiDAR (the ring and ray sensors of one LiDAR share it); empty for kVoxel.
LidarPreset lidarPreset(SensorModel s);

struct ObservationParams {
  bool enabled = true;
  SensorModel sensor = SensorModel::kVoxel;  ///< whose scan rings sample the ground
  bool occlusion = true;
  double max_range = 50.0;          ///< m, horizontal distance from the sensor
  double azimuth_resolution = 0.4;  ///< deg per depth-buffer bin
  double elevation_resolution = 0.4;
  double elevation_min = -35.0;  ///< deg, field of view
  double elevation_max = 15.0;
  double dropout = 0.03;               ///< miss probability near the sensor
  double far_dropout = 0.12;           ///< added at max_range (grows with range^2)
  double false_positive_rate = 0.002;  ///< false voxels per seen voxel
  double flow_noise = 0.10;            ///< m, sd per axis
  /// m, sd of the range of each return along its ray (ray-cast sensors only; HDL-32E and
  /// Pandar64 both state +-2 cm).
  double range_noise = 0.02;
  Status isValid() const;
};

struct MovableFlow {
  uint32_t index = 0;
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();
};

/// `semantics` and `flows` sorted by index; `sensor` in the grid's frame (m); `ground_z` the
/// ground height in that frame (false positives are placed just above it).
std::vector<ObservedVoxel> observe(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                                   const std::vector<MovableFlow>& flows, const Eigen::Vector3f& sensor,
                                   float ground_z, const ObservationParams& params, Rng& rng);

/// An observation with what the sensor covered.
struct Sweep {
  std::vector<ObservedVoxel> voxels;  ///< sorted by index
  /// Bit-packed by linear index, LSB first (OccupancyGrid::observed_mask): the returned cells and
  /// the free cells rays crossed before them. Empty (the whole grid) unless the sensor castsRays.
  std::vector<uint8_t> observed_mask;
};
/// observe() with its coverage: for a sensor that castsRays the ray-cast sweep, else observe()'s
/// voxels and an empty mask.
Sweep observeSweep(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                   const std::vector<MovableFlow>& flows, const Eigen::Vector3f& sensor, float ground_z,
                   const ObservationParams& params, Rng& rng);

}  // namespace occ4d::sim
