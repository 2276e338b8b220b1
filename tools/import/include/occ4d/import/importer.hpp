#pragma once
// Turns an imported LiDAR sequence (input.hpp) into sequence sets in the simulator's directory
// format (docs/SIMULATOR.md), Cam4DOcc's way (docs/IMPORT.md):
//  - static scene: every static-class point of every sweep, aggregated in the world frame and
//    re-expressed in each window's present frame (majority class per voxel);
//  - movable objects: each instance's points (movable-class points inside its box), aggregated in
//    its box frame over all frames, placed by its box at each frame; the inflated occupancy fills
//    every voxel whose centre is inside a movable box;
//  - instance ids (the input's), backward centripetal flow from the box tracks (voxel -> its box
//    centre at the previous keyframe; at an instance's first frame, its own centre);
//  - observations at t <= 0: the single sweep of that frame (voxels with their point classes,
//    probability 1, flow from the box a point is in, 0 outside boxes) with a visibility mask by ray
//    casting from the LiDAR origin;
//  - ego poses (gravity-aligned by default: yaw-only rotation), actions, recorded timestamps.
// Every window of h + 1 + f consecutive frames is one sequence.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/import/input.hpp"
#include "occ4d/model/grid.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/sim/sequence.hpp"

namespace occ4d::import {

struct ImportParams {
  GridSpec grid = GridSpec::coarse();
  int history = 2;  ///< past frames h (as occ4d-sim)
  int future = 4;   ///< future frames f
  /// Replace each ego pose by its gravity-aligned version (rotation about z only, by the pose's
  /// yaw; translation kept). nuScenes poses carry ~2.9 deg of pitch while the road is flat in
  /// the ego frame; applied in full, sweeps a second apart disagree in the world frame.
  bool gravity_aligned = true;
  /// Write observations for the future frames too (for replaying every frame as a sweep).
  bool observe_all = false;
  /// Height of the grid frame's origin above the ego origin (the road), m. Unset: the LiDAR's
  /// own height (T_ego_lidar's z; nuScenes 1.84 m). The grid's z range and the simulator assume
  /// the road at z ~ -1.84 m; a sensor mounted otherwise (PandaSet: 0.28 m) sets this to 1.84.
  /// The origin keeps the LiDAR's x and y; rays are still cast from the LiDAR itself.
  std::optional<double> sensor_height;
  Status isValid() const;
};

/// What the import dropped or set aside, and why (counts over all frames of the input).
struct ImportSummary {
  size_t frames = 0, windows = 0;
  size_t points = 0;        ///< points read
  size_t noise_points = 0;  ///< class 0: dropped everywhere (no voxel, no ray)
  size_t points_outside_grid =
      0;  ///< outside their own frame's grid: no voxel (the ray still clears free space)
  size_t movable_points_outside_boxes =
      0;  ///< movable class, in no movable box: not in the ground truth; observed with flow 0
  size_t static_points_in_boxes = 0;  ///< static class inside a movable box: kept in the static scene
  size_t object_points = 0;           ///< movable points inside their box (aggregated per instance)
  size_t boxes = 0;
  size_t static_class_boxes = 0;  ///< barrier / traffic cone boxes: their points belong to the static scene
  size_t boxes_outside_grid = 0;  ///< movable boxes entirely outside their own frame's grid
  size_t instances = 0;           ///< movable instances
  size_t instances_without_points = 0;  ///< movable instances no sweep hit: boxes only (no fine voxels)
  double min_dt = 0, max_dt = 0;        ///< s between consecutive keyframes
  std::vector<size_t> present_frames;   ///< input frame index of each window's present
};

class Importer {
 public:
  /// Classifies every point and aggregates the static scene and the objects (the costly part is
  /// per window, in window()).
  Importer(const InputSequence& input, const ImportParams& params);

  /// Number of windows (input frames - h - f; 0 when the sequence is too short).
  int windowCount() const;
  /// Window w: present = input frame h + w. Named seq_%05d.
  sim::SequenceData window(int w) const;
  /// Counts over all input frames (complete after construction).
  const ImportSummary& summary() const { return summary_; }

  /// Pose of input frame k's grid frame (ego axes, origin at the LiDAR, or sensor_height above
  /// the ego origin) in the world.
  const Eigen::Isometry3d& T_world_grid(size_t k) const { return T_world_grid_[k]; }
  /// Pose of the ego (the one used: gravity-aligned or full) in the world.
  const Eigen::Isometry3d& T_world_ego(size_t k) const { return T_world_ego_[k]; }

  /// What the observation of input frame k looks like in the grid frame of input frame `ref`.
  struct Observation {
    std::vector<occ4d::sim::ObservedVoxel> voxels;  ///< sorted by index
    std::vector<uint8_t> observed_mask;             ///< packed
    size_t observed_cells = 0;
  };
  Observation observe(size_t k, size_t ref) const;

 private:
  struct Instance {
    int32_t id = 0;
    uint8_t cls = 0;
    std::vector<Eigen::Vector3f> local_points;
  };
  struct FramePoint {
    Eigen::Vector3f lidar;  ///< as read (LiDAR frame of its sweep)
    uint8_t cls = 0;
    int box = -1;  ///< index into the frame's boxes of the movable box holding the point
  };

  Eigen::Isometry3d T_world_box(size_t k, size_t b) const;
  Eigen::Vector3d boxCentreWorld(size_t k, size_t b) const;
  /// Box centre of `instance` at frame k - 1 (world), or at k when it has no box at k - 1.
  Eigen::Vector3d previousCentreWorld(size_t k, size_t b) const;
  int boxOfInstance(size_t k, int32_t id) const;
  sim::FrameData groundTruth(size_t k, size_t ref, const std::vector<uint8_t>& static_labels) const;
  std::vector<uint8_t> staticLabels(size_t ref) const;

  const InputSequence& in_;
  ImportParams p_;
  ImportSummary summary_;
  std::vector<Eigen::Isometry3d> T_world_ego_, T_world_grid_, T_world_lidar_;
  std::vector<std::vector<FramePoint>> frame_points_;  ///< per frame, noise dropped
  std::vector<Eigen::Vector3d> static_world_;
  std::vector<uint8_t> static_cls_;
  std::vector<Instance> instances_;  ///< sorted by id
};

/// Yaw-only version of a pose: rotation about +z by the pose's heading, translation kept.
Eigen::Isometry3d gravityAligned(const Eigen::Isometry3d& T);

}  // namespace occ4d::import
