#pragma once
// The ego's future poses implied by an action condition (Drive-OccWorld, "Diverse Action
// Conditions": velocity (vx, vy), curvature (steering converted to 1/m, as in VAD), trajectory
// (dx, dy) per step, high-level command), or by the ego's own recent motion when none is given.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/model/action.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::forecast {

struct EgoMotionParams {
  /// A left/right command alone becomes an arc whose lateral offset after `command_horizon_s`
  /// is `command_lateral_offset_m`: ST-P3 labels a command "left"/"right" when the ground-truth
  /// trajectory ends more than 2 m to that side at 3 s, so the nominal arc sits clearly past it.
  double command_lateral_offset_m = 3.0;
  double command_horizon_s = 3.0;
  /// A turn command means the car is going to move; below this speed the arc uses it instead.
  double command_min_speed = 3.0;
  double max_curvature = 0.25;  ///< 1/m; a passenger car turns no tighter than ~4 m radius
};

/// Planar ego state in the present ego frame: body-frame velocity and yaw rate, both constant.
struct EgoMotion {
  Eigen::Vector2d velocity_body = Eigen::Vector2d::Zero();  ///< m/s, (forward, left)
  double yaw_rate = 0.0;                                    ///< rad/s
};

/// Velocity and yaw rate from the last two poses of the history (zero with one frame).
EgoMotion egoMotionFromHistory(const std::vector<ObservedFrame>& history);

/// Curvature of the nominal arc for a command at `speed` (0 for forward).
double commandCurvature(Command c, double speed, const EgoMotionParams& params);

/// T_ego0_egoj for j = 0..steps (j = 0 is identity), in the present ego frame.
/// Precedence: trajectory > velocity/curvature/command (velocity sets speed, curvature or
/// command sets turning) > the ego's own motion from the history.
std::vector<Eigen::Isometry3d> egoRelativePoses(const std::vector<ObservedFrame>& history,
                                                const ActionCondition& action, const Horizon& horizon,
                                                const EgoMotionParams& params);

/// The same as world poses: T_world_ego at each step, [0] = the present pose.
std::vector<Eigen::Isometry3d> egoFuturePoses(const std::vector<ObservedFrame>& history,
                                              const ActionCondition& action, const Horizon& horizon,
                                              const EgoMotionParams& params);

}  // namespace occ4d::forecast
