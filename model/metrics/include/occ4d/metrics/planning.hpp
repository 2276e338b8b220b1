#pragma once
// Open-loop planning metrics (Drive-OccWorld Table 4, appendix "Planning"; ST-P3 / UniAD code):
//  - L2 (m) between planned and ground-truth waypoints at 1, 2, 3 s: NoAvg is the error at that
//    step, TemAvg the mean of the errors of every step from 0.5 s up to that time;
//  - collision rate: the ego footprint (4.084 m x 1.85 m, its centre 0.5 m ahead of the waypoint
//    along the heading of the trajectory, rotated by that heading) overlapping ground-truth movable
//    occupancy in BEV; a step where the ground-truth trajectory itself collides is not counted
//    (ST-P3 evaluate_coll). The rate at a step is collisions / samples; NoAvg/TemAvg as for L2. The
//    modified rate of BEV-Planner (appendix eq. 5: a collision at any step up to t) is reported as
//    "cumulative".
//
// The 0.5 m is the public evaluation code's: ST-P3 and UniAD (planning_metrics.py,
// evaluate_single_coll) draw the box from -H/2 + 0.5 to H/2 + 0.5 along the ego's forward axis,
// Drive-OccWorld copies it, SparseDrive-style code shifts it 0.5 m along each waypoint's yaw. ST-P3
// and UniAD do not rotate the box with the heading (it stays aligned with the present ego frame);
// occ4d rotates it (as the yaw-aware code does), which is the same box for a straight trajectory.
//
// Trajectories are waypoints (x, y) in the ego frame of the present, one per future step.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/model/grid.hpp"
#include "occ4d/model/planning_defaults.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d::metrics {

using Trajectory = std::vector<Eigen::Vector2d>;

/// Bird's-eye occupancy: cell (ix, iy) covers origin + [ix, ix+1) * resolution (same for y).
struct BevOccupancy {
  Eigen::Vector2d origin{-51.2, -51.2};
  Eigen::Vector2d resolution{0.512, 0.512};
  int nx = 0;
  int ny = 0;
  std::vector<uint8_t> occupied;  ///< row-major over (ix, iy): ix * ny + iy

  bool at(int ix, int iy) const { return occupied[size_t(ix) * size_t(ny) + size_t(iy)] != 0; }
  void set(int ix, int iy) { occupied[size_t(ix) * size_t(ny) + size_t(iy)] = 1; }
  static BevOccupancy empty(const Eigen::Vector2d& origin, const Eigen::Vector2d& resolution, int nx, int ny);
};

/// Projects voxels (linear indices of `grid`) onto the grid's x-y plane, all heights.
BevOccupancy bevFromVoxels(const GridSpec& grid, const std::vector<uint32_t>& indices);

struct EgoFootprint {
  double length = kEgoLength;  ///< m, along the heading
  double width = kEgoWidth;    ///< m
  double centre_ahead = 0.5;   ///< m from the waypoint to the box centre, along the heading
};

/// Heading of each waypoint: direction from the previous waypoint (the origin for the first);
/// a step shorter than 1 cm keeps the previous heading (0 at the start).
std::vector<double> trajectoryHeadings(const Trajectory& traj);

/// Centre of the footprint of an ego at `waypoint` with heading `yaw`: centre_ahead along the heading.
Eigen::Vector2d footprintCentre(const Eigen::Vector2d& waypoint, double yaw, const EgoFootprint& fp);

/// True if the footprint of an ego at `waypoint` with heading `yaw` (its box centred at
/// footprintCentre) covers an occupied cell centre.
bool footprintCollides(const BevOccupancy& bev, const Eigen::Vector2d& waypoint, double yaw,
                       const EgoFootprint& fp);

/// Per-step L2 error; the trajectories must have the same length.
std::vector<double> l2PerStep(const Trajectory& pred, const Trajectory& gt);

struct StepCollisions {
  std::vector<uint8_t> collided;  ///< the planned footprint hits occupancy (and is counted)
  std::vector<uint8_t> excluded;  ///< the ground-truth footprint itself collides: not counted
};
StepCollisions collisionsPerStep(const Trajectory& pred, const Trajectory& gt,
                                 const std::vector<BevOccupancy>& bev, const EgoFootprint& fp = {});

/// Metric at 1, 2, 3 s (NaN where the horizon is longer than the trajectories).
struct HorizonValues {
  double at1 = 0.0, at2 = 0.0, at3 = 0.0;
  double average() const;  ///< mean of the defined ones (the tables' "Avg.")
};

struct PlanningScores {
  HorizonValues l2_noavg, l2_temavg;
  HorizonValues collision_noavg, collision_temavg;  ///< fraction (x100 for %)
  HorizonValues collision_cumulative;               ///< BEV-Planner's rate (eq. 5), fraction
  std::vector<double> l2_per_step, collision_per_step;
  int samples = 0;
  int excluded_steps = 0;  ///< steps skipped because the ground truth collides
};

class PlanningAccumulator {
 public:
  /// `dt` is the waypoint spacing (0.5 s in nuScenes).
  explicit PlanningAccumulator(double dt = 0.5, EgoFootprint fp = {}) : dt_(dt), fp_(fp) {}
  /// Adds one sample; why not if the lengths disagree or the step count differs from earlier
  /// samples.
  Status add(const Trajectory& pred, const Trajectory& gt, const std::vector<BevOccupancy>& bev);
  PlanningScores scores() const;

 private:
  double dt_;
  EgoFootprint fp_;
  size_t steps_ = 0;
  int samples_ = 0;
  int excluded_ = 0;
  std::vector<double> l2_sum_;
  std::vector<double> coll_sum_;
  std::vector<double> cumulative_sum_;
};

}  // namespace occ4d::metrics
