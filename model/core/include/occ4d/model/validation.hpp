#pragma once
// Input checking for frames: every frame is checked whole before it may touch the map.
// A rejected frame carries a reason (counted per reason by the server) and a message
// the sender can act on.

#include <cstddef>
#include <string>
#include <string_view>

#include "occ4d/model/frame.hpp"

namespace occ4d {

enum class RejectReason : uint8_t {
  kNone = 0,
  kBadGrid,            ///< grid spec invalid (sizes, voxel count)
  kSizeMismatch,       ///< declared sizes disagree (step count, step numbering, ...)
  kIndexOutOfGrid,     ///< a voxel index past the grid's voxel count
  kNonFinite,          ///< NaN/Inf in pose, stamp, dt, flow or probability
  kProbabilityRange,   ///< a probability outside [0, 1]
  kUnknownClass,       ///< class outside 1..16 (0 = free is never listed)
  kTimeBackwards,      ///< stamp older than the last accepted one of the same source
  kOversized,          ///< more steps or voxels than the server accepts
  kBadPose,            ///< rotation part is not a rotation
  kBadTimeStep,        ///< dt not > 0
  kCount
};

std::string_view reasonName(RejectReason r);

struct FrameLimits {
  size_t max_steps = 16;
  size_t max_voxels_per_step = 4'000'000;
  size_t max_total_voxels = 16'000'000;
};

struct Validation {
  RejectReason reason = RejectReason::kNone;
  std::string message;
  bool ok() const { return reason == RejectReason::kNone; }
  static Validation fail(RejectReason r, std::string m) { return {r, std::move(m)}; }
};

/// Checks everything that can be checked from the frame alone (not time order per source).
Validation validateFrame(const ForecastFrame& frame, const FrameLimits& limits);
Validation validateObserved(const ObservedFrame& frame, const FrameLimits& limits);
/// Pose must be finite with an orthonormal rotation (det ~ 1).
Validation validatePose(const Eigen::Isometry3d& T_world_ego);

}  // namespace occ4d
