#include "occ4d/forecast/motion.hpp"

#include <algorithm>
#include <cmath>

#include "occ4d/model/classes.hpp"

namespace occ4d::forecast {

MotionLimits defaultLimitsForClass(int cls) {
  switch (static_cast<SemanticClass>(cls)) {
    case SemanticClass::kPedestrian:
      return {3.0, 2.0, 10.0};  // walking/running, turns on the spot
    case SemanticClass::kBicycle:
      return {12.0, 1.2, 0.4};
    case SemanticClass::kMotorcycle:
      return {35.0, 1.2, 0.3};
    case SemanticClass::kCar:
      return {40.0, 1.0, 0.25};
    case SemanticClass::kBus:
    case SemanticClass::kTruck:
    case SemanticClass::kTrailer:
      return {30.0, 0.6, 0.12};
    case SemanticClass::kConstructionVehicle:
      return {15.0, 0.6, 0.15};
    default:
      return {0.0, 0.0, 0.0};  // static classes do not move
  }
}

MotionEstimate estimateMotion(const std::vector<TrackPoint>& track, const MotionLimits& limits,
                              const MotionFitParams& params) {
  MotionEstimate m;
  if (track.size() < 2) return m;
  const size_t n = track.size() - 1;  // intervals
  std::vector<double> mid_t(n), heading(n), speed(n);
  for (size_t i = 0; i < n; ++i) {
    const double dt = track[i + 1].t - track[i].t;
    const Eigen::Vector2d d = track[i + 1].centre - track[i].centre;
    mid_t[i] = 0.5 * (track[i].t + track[i + 1].t);
    heading[i] = std::atan2(d.y(), d.x());
    speed[i] = dt > 1e-9 ? d.norm() / dt : 0.0;
  }
  // Unwrap so that the slope across the +-pi seam is right.
  for (size_t i = 1; i < n; ++i) {
    while (heading[i] - heading[i - 1] > M_PI) heading[i] -= 2 * M_PI;
    while (heading[i] - heading[i - 1] < -M_PI) heading[i] += 2 * M_PI;
  }
  bool all_fast = true;
  for (double s : speed) all_fast = all_fast && s >= params.min_turn_speed;
  double w = 0.0;
  if (n >= 2 && all_fast) {
    double mt = 0.0, mh = 0.0;
    for (size_t i = 0; i < n; ++i) mt += mid_t[i], mh += heading[i];
    mt /= double(n), mh /= double(n);
    double sxy = 0.0, sxx = 0.0;
    for (size_t i = 0; i < n; ++i) {
      sxy += (mid_t[i] - mt) * (heading[i] - mh);
      sxx += (mid_t[i] - mt) * (mid_t[i] - mt);
    }
    if (sxx > 1e-12) w = sxy / sxx;
  }
  // Constant speed: the mean over the intervals (less noisy than the last one alone); the chord
  // of an arc is shorter than the arc by sin(a/2)/(a/2), a = turn over the interval.
  double s = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double half = 0.5 * w * (track[i + 1].t - track[i].t);
    s += std::abs(half) > 1e-9 ? speed[i] * half / std::sin(half) : speed[i];
  }
  s /= double(n);
  s = std::min(s, limits.max_speed);
  if (s < params.min_speed) return m;
  const double w_max = std::min(limits.max_yaw_rate, limits.max_curvature * s);
  w = std::clamp(w, -w_max, w_max);
  // Heading at the last point: the last chord's (mid-interval) heading turned on by half an interval.
  const double h_now = heading[n - 1] + w * (track[n].t - mid_t[n - 1]);
  m.velocity = s * Eigen::Vector2d(std::cos(h_now), std::sin(h_now));
  m.yaw_rate = w;
  m.moving = true;
  return m;
}

PlanarStep ctrvStep(double heading, double curvature, double distance) {
  PlanarStep step;
  const double a = curvature * distance;
  Eigen::Vector2d local;
  if (std::abs(a) < 1e-9) {
    local = {distance, 0.0};
  } else {
    local = {std::sin(a) / curvature, (1.0 - std::cos(a)) / curvature};
  }
  step.displacement = Eigen::Rotation2Dd(heading) * local;
  step.yaw = a;
  return step;
}

}  // namespace occ4d::forecast
