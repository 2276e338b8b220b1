#pragma once
// Per-instance motion from its centre history: constant velocity or constant turn rate and
// velocity (CTRV), bounded per class (pedestrians are slow, vehicles have a bounded curvature).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace occ4d::forecast {

struct MotionLimits {
  double max_speed = 40.0;      ///< m/s
  double max_yaw_rate = 1.0;    ///< rad/s
  double max_curvature = 0.25;  ///< 1/m (|yaw rate| <= curvature * speed)
};

/// Default limits of a semantic class (nuScenes labels, see classes.hpp).
MotionLimits defaultLimitsForClass(int cls);

/// One observed centre of an instance (world frame, planar).
struct TrackPoint {
  double t = 0.0;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
};

struct MotionEstimate {
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  ///< at the last point's time, same frame
  double yaw_rate = 0.0;                               ///< rad/s
  bool moving = false;                                 ///< speed above the stationary threshold
};

struct MotionFitParams {
  double min_speed = 0.3;       ///< m/s; below, the instance is stationary (no drift from noise)
  double min_turn_speed = 1.0;  ///< m/s; below, headings are noise and the yaw rate is 0
};

/// CTRV fit from >= 2 points (oldest first, strictly increasing times): per interval the chord
/// gives the heading at its middle and, corrected by the arc/chord ratio, the speed; the yaw rate
/// is the least-squares slope of those headings over time; the velocity is extrapolated to the
/// last point's time. With < 2 points the estimate is zero (the caller uses flow instead).
MotionEstimate estimateMotion(const std::vector<TrackPoint>& track, const MotionLimits& limits,
                              const MotionFitParams& params);

/// Rigid planar motion of an instance after travelling `distance` (m) along a CTRV path with
/// heading `heading` (rad) and curvature `curvature` (1/m) from the origin: displacement and yaw.
struct PlanarStep {
  Eigen::Vector2d displacement = Eigen::Vector2d::Zero();
  double yaw = 0.0;
};
PlanarStep ctrvStep(double heading, double curvature, double distance);

}  // namespace occ4d::forecast
