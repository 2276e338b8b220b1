#pragma once
// The built-in demo scene: a road with a few boxes moving at constant velocity, whose exact
// future is known. It publishes oracle forecasts (what a perfect world model would say), so that
// the server, queries and tests have ground truth before any learned or kinematic forecaster.

#include <string>
#include <vector>

#include "occ4d/model/frame.hpp"

namespace occ4d::scene {

struct MovingBox {
  std::string name;
  uint8_t cls = 4;                      ///< nuScenes-Occupancy class
  Eigen::Vector2d start_world;          ///< centre at t = 0 (m)
  Eigen::Vector2d velocity_world;       ///< m/s
  Eigen::Vector3d size{4.0, 1.8, 1.6};  ///< length, width, height (m), box axis-aligned with velocity
  double z_bottom = -1.8;               ///< box bottom (m, world)

  Eigen::Vector2d centerAt(double t) const { return start_world + velocity_world * t; }
};

struct BoxScene {
  std::vector<MovingBox> boxes;
  double ego_speed = 0.0;  ///< the ego drives along +x at this speed (m/s)
  bool ground = true;      ///< a driveable road strip |y| < 7 m at z = -2 m

  /// The default demo: a car ahead in the ego lane, an oncoming car, a crossing pedestrian, a
  /// parked truck, with the ego driving at 5 m/s.
  static BoxScene demo();

  Eigen::Isometry3d egoPoseAt(double t) const;
  /// Oracle forecast issued at t0 with steps j = 0..f (dt apart) on `grid`, in the ego frame at t0.
  ForecastFrame forecast(double t0, uint32_t f, double dt, const GridSpec& grid, const std::string& source_id,
                         uint64_t seq) const;
  /// What a perfect perception would observe at t.
  ObservedFrame observe(double t, const GridSpec& grid) const;

 private:
  OccupancyGrid occupancyAt(double t, double dt, const Eigen::Isometry3d& T_world_ego,
                            const GridSpec& grid) const;
};

}  // namespace occ4d::scene
