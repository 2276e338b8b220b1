#pragma once
// Cam4DOcc-style sequences cut from a simulated scene: h past + present + f future frames, every
// frame expressed in the ego (LiDAR) frame of the present, as Cam4DOcc builds its dataset
// ("transforming movable objects at different timestamps into the present coordinate system").
// Per frame: fine-grained semantic occupancy (17 classes; objects are surfaces of their detailed
// shape), inflated movable occupancy (every voxel inside a movable object's bounding box), its
// instance ids and backward centripetal flow. Past frames also get what perception would report
// (observation.hpp). The ego's actions and the ST-P3 command come with the sequence.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/action.hpp"
#include "occ4d/model/frame.hpp"
#include "occ4d/model/grid.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/sim/observation.hpp"
#include "occ4d/sim/scene.hpp"

namespace occ4d::sim {

struct SequenceParams {
  GridSpec grid = GridSpec::coarse();
  double dt = 0.5;      ///< s between frames (nuScenes keyframes, 2 Hz)
  int history = 2;      ///< past frames h
  int future = 4;       ///< future frames f (4 or 6 in the paper's protocols)
  double warmup = 2.0;  ///< s simulated before the first frame, so motion is settled
  SceneParams scene;
  ObservationParams observation;
  Status isValid() const;
};

/// One voxel of the inflated movable occupancy.
struct MovableLabel {
  uint32_t index = 0;
  uint8_t cls = 0;
  uint32_t instance = 0;
  /// Backward centripetal flow (m, present ego frame): to the instance's centre at t - dt.
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();
};

struct FrameData {
  int t = 0;  ///< step relative to the present (-h..f)
  /// s relative to the present: t * dt for simulated sets, the recorded time for imported ones
  /// (real keyframes are 0.45-0.55 s apart). Strictly increasing with t.
  double stamp = 0.0;
  /// Recorded absolute time (microseconds, e.g. nuScenes timestamp_us); absent for simulated sets.
  std::optional<int64_t> timestamp_us;
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();  ///< ego pose at this frame
  std::vector<SemanticVoxel> semantics;                           ///< fine-grained, sorted by index
  std::vector<MovableLabel> movable;                              ///< inflated, sorted by index
  /// Optional P(movable) per `movable` entry (predictions may carry it; VPQ's NMS uses it).
  std::vector<float> movable_probability;
  bool has_instances = true;  ///< false for predictions without instance ids
};

struct ObservedData {
  int t = 0;
  std::vector<ObservedVoxel> voxels;  ///< sorted by index, present ego frame
  /// Cells the sensor observed (OccupancyGrid::observed_mask layout: bit-packed by linear index,
  /// LSB first, ceil(cells / 8) bytes). Empty = the whole grid is covered (simulated sets, whose
  /// observation model reports every cell it does not list as free).
  std::vector<uint8_t> observed_mask;
};

/// Ego action of one future step j (docs/DESIGN.md "World model"; Drive-OccWorld action conditions).
struct EgoAction {
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< m/s in the ego frame of step j
  double curvature = 0.0;                              ///< 1/m, + = left
  Eigen::Vector2d delta = Eigen::Vector2d::Zero();     ///< (dx, dy) from step j-1, its ego frame
};

struct SequenceData {
  std::string name;
  uint64_t seed = 0;
  uint64_t index = 0;
  std::string layout;
  GridSpec grid;
  double dt = 0.5;
  int history = 2;
  int future = 4;
  Eigen::Isometry3d T_world_present = Eigen::Isometry3d::Identity();
  std::vector<FrameData> frames;                ///< t = -h..f in order (a prediction may hold 0..f)
  std::vector<ObservedData> observed;           ///< t = -h..0
  std::vector<EgoAction> actions;               ///< j = 1..f
  std::vector<Eigen::Vector2d> ego_trajectory;  ///< ego at j = 1..f, present frame (m)
  std::vector<double> ego_yaw;                  ///< j = 1..f, present frame (rad)
  Command command = Command::kForward;
  /// A planner's trajectory (predictions); the evaluator falls back to ego_trajectory.
  std::optional<std::vector<Eigen::Vector2d>> planned_trajectory;
  ObservationParams observation;

  const FrameData* frameAt(int t) const;
};

/// ST-P3's command label: left / right when the final lateral offset of the future trajectory is
/// beyond +2 m / -2 m, else forward.
Command commandFromTrajectory(const std::vector<Eigen::Vector2d>& trajectory, double threshold = 2.0);

/// Generates sequence `index` of a set: the scene and all noise come from Rng(seed, index).
SequenceData generateSequence(const SequenceParams& params, uint64_t seed, uint64_t index);

/// Rasterises the scene at time t into `grid` placed in the frame T_world_ref (fine semantics and
/// inflated movable labels; flow to the centres at t - dt, or to the own centre when t - dt is
/// before the scene's start).
FrameData rasteriseFrame(const Scene& scene, double t, double dt, const Eigen::Isometry3d& T_world_ref,
                         const GridSpec& grid);

/// The observation of past frame t as an ObservedFrame (voxels in the present ego frame, which is
/// the frame's T_world_ego, so the pair stays consistent). Its stamp is the frame's stamp (t * dt
/// when the set has no frame t) and its occupancy carries the observed mask when the set has one.
ObservedFrame toObservedFrame(const SequenceData& seq, int t);
/// The ground truth of steps 0..f as an oracle ForecastFrame issued at the present.
ForecastFrame toOracleForecast(const SequenceData& seq, const std::string& source_id,
                               uint64_t sequence_number);

}  // namespace occ4d::sim
