#pragma once
// The time-layered store: one LayerTree (OctoMap) per absolute layer key k = round(t / dt),
// in a fixed world frame. Forecast frames are fused into it (docs/DESIGN.md "Time layers"); queries
// read it concurrently and always see whole frames (one writer lock per frame).
//
// Free space is kept implicitly: each layer remembers the coverages (grid box, pose, weight,
// free probability) of the frames fused into it. A voxel that no frame ever reported occupied is
// not stored; its belief is the fusion rule folded over the coverages that contain it. Voxels that
// were reported occupied at least once are stored leaves; a frame updates only the leaves it
// reports, and a stored leaf's later free-space updates are folded in when it is read or next
// reported (it records the coverage it is current through). This gives exactly the per-voxel rule
// (tests compare against a naive per-voxel OctoMap loop) while a frame costs only its reports.
//
// A step with an observed-cell mask (a sensor observation, or a forecast made from one) covers
// only the cells of its mask plus the ones it reports: elsewhere it changes nothing, and a voxel
// that no coverage of its layer observed answers unknown.

#include <Eigen/Geometry>
#include <atomic>
#include <map>
#include <memory>
#include <optional>
#include <shared_mutex>
#include <string>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d/model/fusion.hpp"
#include "occ4d/model/layer_cloud.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/server/layer_tree.hpp"

namespace occ4d::server {

struct MapParams {
  double resolution = 0.2;              ///< map voxel edge (m); frames of other voxel sizes are resampled
  double layer_dt = 0.5;                ///< layer spacing Delta (s)
  double window_radius = 80.0;          ///< rolling window: horizontal radius (m) around the newest ego
  double history_s = 2.0;               ///< past layers older than newest stamp - history_s are dropped
  size_t max_coverages_per_layer = 32;  ///< implicit free space remembers this many coverages per layer
  int fusion_threads = 2;               ///< layers of one frame are fused in parallel
  FusionParams fusion;

  Status isValid() const;
};

enum class VoxelState : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

struct PointAnswer {
  VoxelState state = VoxelState::kUnknown;
  float probability = 0.0f;
  uint8_t cls = 0;
  Eigen::Vector3f flow_world = Eigen::Vector3f::Zero();
};

struct FlowFollowAnswer {
  PointAnswer at;
  Eigen::Vector3f velocity_world = Eigen::Vector3f::Zero();
  bool future_valid = false;
  Eigen::Vector3f future_position = Eigen::Vector3f::Zero();
};

struct BoxAnswerVoxel {
  Eigen::Vector3f center_world;
  float probability = 0.0f;
  uint8_t cls = 0;
};

struct LayerSummary {
  int64_t key = 0;
  double t = 0.0;
  size_t voxels = 0;
  size_t coverages = 0;
  /// version() after the last frame that changed this layer's stored voxels or coverages (the
  /// rolling window moving with the present changes what it answers too: see newestPose()).
  uint64_t changed_at = 0;
};

/// Every voxel of one layer that a query at the layer's time answers known, as points in the world
/// frame or the newest ego frame (see TimeLayeredMap::observedLayer).
struct ObservedLayer {
  LayerCloud occupied;           ///< the stored leaves that answer occupied: layerCloud's points
  LayerCloud implicit_occupied;  ///< unstored voxels that answer occupied (a step's free_probability
                                 ///< above the threshold), label 0, no flow; usually empty
  LayerCloud free;               ///< observed voxels that answer free, stored or not, label 0, no flow
};

struct FuseStats {
  size_t layers_touched = 0;
  size_t map_reports = 0;    ///< occupied map-voxel updates (after resampling)
  size_t steps_skipped = 0;  ///< steps older than the history window
  double prepare_ms = 0.0;   ///< resampling and sorting, outside the lock
  double memory_ms = 0.0;    ///< faulting in node memory for the expected new leaves, outside the lock
  size_t new_leaves = 0;     ///< leaves the frame created
  double apply_ms = 0.0;     ///< under the writer lock; the frame is visible to queries after it
  double cleanup_ms = 0.0;   ///< freeing the layers that expired, after the lock is released
};

/// How a frame stands to the map's present (docs/PROTOCOL.md "Time rule"). The present is the
/// newest stamp of the frames that move it (the clock source's, chosen by the server's MapClock):
/// it decides which layers expire, where the rolling window is centred and the ego's motion. A
/// frame that follows the present is fused into the layers around it and moves none of that.
enum class FrameClock { kMovesPresent, kFollowsPresent };

class TimeLayeredMap {
 public:
  explicit TimeLayeredMap(MapParams params);
  ~TimeLayeredMap();

  const MapParams& params() const { return params_; }

  /// Fuses a frame that passed validateFrame(). Readers see all of it or none of it.
  FuseStats fuse(const ForecastFrame& frame, FrameClock clock = FrameClock::kMovesPresent);

  bool empty() const;
  /// Increases with every fused frame: derived data (e.g. the planner's cost maps) keyed by it
  /// stays valid while it does not change.
  uint64_t version() const;
  /// The map's present: the newest stamp of the frames that moved it (FrameClock).
  double newestStamp() const;
  Eigen::Isometry3d newestPose() const;
  /// Ego speed (m/s) from the two newest frame poses; 0 until two frames were fused.
  double egoSpeed() const;
  /// Ego acceleration (m/s^2) from the speeds between the three newest frame poses; 0 until three
  /// frames were fused (the learned planner reads it as ego status).
  double egoAcceleration() const;
  /// True while a frame is being applied under the writer lock (a reader would wait for it): a
  /// hint for callers that can do something else meanwhile (the server's dispatch thread answers
  /// small queries itself only when this is false). Racy by nature: a frame may start right after.
  bool applying() const { return applying_.load(std::memory_order_relaxed); }

  /// Occupancy at absolute time t (s); between two layers the probability is interpolated
  /// linearly; unknown where either layer is unknown, beyond the layers, or outside the window.
  std::vector<PointAnswer> query(const std::vector<Eigen::Vector3d>& p_world, double t) const;
  /// Occupied voxels whose centres lie in the box, at most max_voxels (truncated says if cut).
  std::vector<BoxAnswerVoxel> box(const Eigen::AlignedBox3d& box_world, double t, size_t max_voxels,
                                  bool* truncated) const;
  /// Flow at t, and each point's object followed along the flow to t + follow_dt.
  std::vector<FlowFollowAnswer> flow(const std::vector<Eigen::Vector3d>& p_world, double t,
                                     double follow_dt) const;

  std::vector<LayerSummary> layers() const;
  /// One map voxel of one layer, stored or implicit; nullopt where never covered. For tests.
  std::optional<VoxelBelief> beliefAt(int64_t layer_key, const octomap::OcTreeKey& key) const;
  /// Occupied voxels of one layer as points (world frame, or the newest ego frame).
  LayerCloud layerCloud(int64_t key, bool ego_frame, float min_probability) const;
  /// Occupied, implicitly occupied and free voxels of one layer, read under one lock: what an
  /// occupancy query at the layer's time answers for each voxel (unknown ones are left out; the
  /// rolling window applies). The free voxels are the layer's stored free leaves and the voxels of
  /// its coverages' boxes that a coverage observed; this walks every voxel of those boxes, so it
  /// costs time and memory per observed voxel (what .bt / .ot export needs, not PCD).
  ObservedLayer observedLayer(int64_t key, bool ego_frame) const;

  struct Layer;

 private:
  const Layer* findLayer(int64_t key) const;
  PointAnswer answerAt(const Layer& layer, const Eigen::Vector3f& p_world) const;
  PointAnswer answerAtTime(const Eigen::Vector3f& p_world, double t) const;
  bool inWindow(const Eigen::Vector3f& p_world) const;
  /// observedLayer (with_unstored: also the voxels that are not stored) or layerCloud; under the lock.
  ObservedLayer observedLocked(int64_t key, bool ego_frame, float min_probability, bool with_unstored) const;
  /// A frame that moves the present: newest stamp and pose (and the two before, for the ego's motion).
  void advancePresentLocked(const ForecastFrame& frame);
  /// Drops far voxels and moves expired layers out of the map (the caller frees them unlocked).
  std::vector<std::unique_ptr<Layer>> evictLocked();

  MapParams params_;
  /// Key arithmetic of the map's resolution (coordToKey, centerOf); holds no voxels. Building an
  /// OctoMap tree allocates, so fusion and box queries share this one (its key methods are const).
  const LayerTree keys_;
  mutable std::shared_mutex mutex_;
  std::atomic<bool> applying_{false};
  /// What the last frames' applies measured, for sizing the node memory prepared outside the
  /// writer lock (NodeArena::prepare): the share of reports into a layer with leaves that
  /// created a leaf, and the node bytes (leaf, inner nodes, children arrays) per new leaf.
  std::atomic<double> new_leaf_share_{1.0};
  std::atomic<double> bytes_per_new_leaf_{192.0};  // spread leaves: 167-205 measured
  std::map<int64_t, std::unique_ptr<Layer>> layers_;
  bool has_pose_ = false;
  uint64_t version_ = 0;
  double newest_stamp_ = 0.0;
  Eigen::Isometry3d newest_T_world_ego_ = Eigen::Isometry3d::Identity();
  double previous_stamp_ = 0.0;
  Eigen::Isometry3d previous_T_world_ego_ = Eigen::Isometry3d::Identity();
  bool has_previous_ = false;
  double before_previous_stamp_ = 0.0;
  Eigen::Isometry3d before_previous_T_world_ego_ = Eigen::Isometry3d::Identity();
  bool has_before_previous_ = false;
};

/// The frame cell whose box contains a map voxel's centre (may be outside the grid), by definition: the naive
/// reference fuses with it and tests check the fast path (cellTransformOf, resample.hpp) against it.
inline Eigen::Vector3i frameCellOfMapCenter(const Eigen::Isometry3f& T_ego_world, const GridSpec& grid,
                                            const Eigen::Vector3f& center_world) {
  return grid.cellOf(T_ego_world * center_world);
}

}  // namespace occ4d::server
