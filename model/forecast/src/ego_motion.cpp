#include "occ4d/forecast/ego_motion.hpp"

#include <algorithm>
#include <cmath>

namespace occ4d::forecast {
namespace {

double yawOf(const Eigen::Matrix3d& R) { return std::atan2(R(1, 0), R(0, 0)); }

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// Planar pose in the present ego frame; z, roll and pitch of the present are kept.
Eigen::Isometry3d planar(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

// Position after time tau of a body moving with constant body-frame velocity u and yaw rate w,
// starting at the origin with heading 0: integral of R(w t) u dt.
Eigen::Vector2d ctrvDisplacement(const Eigen::Vector2d& u, double w, double tau) {
  if (std::abs(w * tau) < 1e-9) return u * tau;
  const double s = std::sin(w * tau) / w;
  const double c = (1.0 - std::cos(w * tau)) / w;
  return {s * u.x() - c * u.y(), c * u.x() + s * u.y()};
}

}  // namespace

EgoMotion egoMotionFromHistory(const std::vector<ObservedFrame>& history) {
  EgoMotion m;
  if (history.size() < 2) return m;
  const ObservedFrame& prev = history[history.size() - 2];
  const ObservedFrame& cur = history.back();
  const double dt = cur.stamp - prev.stamp;
  if (!(dt > 1e-6)) return m;
  const Eigen::Isometry3d T_prev_cur = prev.T_world_ego.inverse() * cur.T_world_ego;
  const double dyaw = yawOf(T_prev_cur.linear());
  // Chord from prev to cur, in the current ego frame. On an arc the chord runs at half the heading
  // change, so the velocity at the present is the chord turned by dyaw/2, with the arc's length.
  const Eigen::Vector2d chord_cur = (cur.T_world_ego.linear().transpose() *
                                     (cur.T_world_ego.translation() - prev.T_world_ego.translation()))
                                        .head<2>();
  const double half = 0.5 * dyaw;
  const double arc_over_chord = std::abs(half) > 1e-6 ? half / std::sin(half) : 1.0;
  const Eigen::Rotation2Dd turn(half);
  m.velocity_body = turn * chord_cur * (arc_over_chord / dt);
  m.yaw_rate = dyaw / dt;
  return m;
}

double commandCurvature(Command c, double speed, const EgoMotionParams& params) {
  if (c == Command::kForward) return 0.0;
  const double arc = std::max(std::abs(speed), 1e-3) * params.command_horizon_s;
  const double target = params.command_lateral_offset_m;
  // Lateral offset of an arc of length `arc` and curvature k: (1 - cos(k * arc)) / k, increasing
  // in k until k * arc ~ 2.33 rad; bisect on that branch.
  auto lateral = [arc](double k) { return k < 1e-12 ? 0.0 : (1.0 - std::cos(k * arc)) / k; };
  double hi = std::min(params.max_curvature, 2.3 / arc);
  double k = hi;
  if (lateral(hi) > target) {
    double lo = 0.0;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (lateral(mid) < target ? lo : hi) = mid;
    }
    k = 0.5 * (lo + hi);
  }
  return c == Command::kLeft ? k : -k;
}

std::vector<Eigen::Isometry3d> egoRelativePoses(const std::vector<ObservedFrame>& history,
                                                const ActionCondition& action, const Horizon& horizon,
                                                const EgoMotionParams& params) {
  std::vector<Eigen::Isometry3d> poses;
  poses.reserve(horizon.steps + 1);
  poses.push_back(Eigen::Isometry3d::Identity());

  if (!action.trajectory.empty()) {
    // Each (dx, dy) is in the ego frame of the step before. On a circular arc the chord makes
    // half the heading change with the old heading, hence the new heading = old + 2 * chord angle.
    // Steps past the end of the given trajectory repeat its last step.
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (uint32_t j = 1; j <= horizon.steps; ++j) {
      const Eigen::Vector2d d = action.trajectory[std::min<size_t>(j - 1, action.trajectory.size() - 1)];
      double dyaw = 0.0;
      if (d.norm() > 1e-3)
        dyaw = d.x() >= 0.0 ? 2.0 * std::atan2(d.y(), d.x()) : 2.0 * std::atan2(-d.y(), -d.x());
      dyaw = std::clamp(wrapAngle(dyaw), -M_PI / 2, M_PI / 2);
      T = T * planar(d.x(), d.y(), dyaw);
      poses.push_back(T);
    }
    return poses;
  }

  const EgoMotion hist = egoMotionFromHistory(history);
  Eigen::Vector2d u = action.velocity ? *action.velocity : hist.velocity_body;
  double w = 0.0;
  const double forward_sign = u.x() < 0.0 ? -1.0 : 1.0;  // reversing turns the other way round
  if (action.curvature) {
    w = *action.curvature * u.norm() * forward_sign;
  } else if (action.command) {
    if (*action.command != Command::kForward && u.norm() < params.command_min_speed)
      u = u.norm() > 1e-3 ? Eigen::Vector2d(u.normalized() * params.command_min_speed)
                          : Eigen::Vector2d(params.command_min_speed, 0.0);
    w = commandCurvature(*action.command, u.norm(), params) * u.norm() * forward_sign;
  } else if (!action.velocity) {
    w = hist.yaw_rate;  // no action at all: the ego keeps doing what it did
  }
  for (uint32_t j = 1; j <= horizon.steps; ++j) {
    const double tau = j * horizon.dt;
    const Eigen::Vector2d p = ctrvDisplacement(u, w, tau);
    poses.push_back(planar(p.x(), p.y(), w * tau));
  }
  return poses;
}

std::vector<Eigen::Isometry3d> egoFuturePoses(const std::vector<ObservedFrame>& history,
                                              const ActionCondition& action, const Horizon& horizon,
                                              const EgoMotionParams& params) {
  std::vector<Eigen::Isometry3d> rel = egoRelativePoses(history, action, horizon, params);
  const Eigen::Isometry3d T_world_ego0 =
      history.empty() ? Eigen::Isometry3d::Identity() : history.back().T_world_ego;
  for (auto& T : rel) T = T_world_ego0 * T;
  return rel;
}

}  // namespace occ4d::forecast
