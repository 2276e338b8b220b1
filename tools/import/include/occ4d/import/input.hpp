#pragma once
// occ4d's import format (docs/IMPORT.md): a directory with sequence.json and one frame_NN/
// directory per LiDAR keyframe holding the sweep with a class per point and the tracked boxes,
// all in the LiDAR frame. readInput checks everything it reads and says which file is wrong and how.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"

namespace occ4d::import {

/// One annotated 3D box in the LiDAR frame: bottom centre, extents along its own x (w) and y (l)
/// axes at yaw 0, height, yaw about the LiDAR's +z.
struct InputBox {
  Eigen::Vector3f bottom_centre = Eigen::Vector3f::Zero();
  float w = 0, l = 0, h = 0;
  float yaw = 0;
  uint8_t cls = 0;
  int32_t instance = 0;  ///< >= 1, stable across frames
};

struct InputFrame {
  std::string dir;  ///< e.g. frame_00
  int64_t timestamp_us = 0;
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_ego_lidar = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Vector3f> points;  ///< LiDAR frame (m)
  std::vector<uint8_t> labels;          ///< one class 0..16 per point (0 = noise)
  std::vector<InputBox> boxes;
};

struct InputSequence {
  std::string root;
  std::vector<InputFrame> frames;  ///< in time order
};

/// Reads and checks `root` (sequence.json + frame dirs). On a fault: why not, a message naming
/// the file and what is wrong (missing file, bad JSON, array lengths that disagree, non-finite
/// points, class ids outside 0..16, quaternions that are not unit, timestamps not increasing, ...).
/// `progress(done, total)` is called after each frame is read.
StatusOr<InputSequence> readInput(const std::string& root,
                                  const std::function<void(size_t, size_t)>& progress = {});

}  // namespace occ4d::import
