#pragma once
// Realistic-looking synthetic BEV scenes for tests, benchmarks and demos: a four-lane road along x
// with a crossing street, buildings off the road, and cars moving at constant velocity in their
// lanes, rasterised per future layer, with low-probability forecast noise around them.

#include <cstdint>
#include <vector>

#include "occ4d/planner/bev.hpp"

namespace occ4d::planner {

struct SyntheticAgent {
  Eigen::Vector2d p0_ego = Eigen::Vector2d::Zero();  ///< centre at t = 0, present ego frame
  Eigen::Vector2d v_ego = Eigen::Vector2d::Zero();   ///< m/s
  double length = 4.5, width = 1.9;
  double heading() const;  ///< along v (0 when standing)
};

struct SyntheticSceneSpec {
  uint64_t seed = 1;
  int num_agents = 12;
  int num_layers = 6;
  double dt = 0.5;
  double road_half_width = 7.0;     ///< m, road along x centred on y = 0
  double cross_street_x = 26.0;     ///< m, centre of the crossing street (along y), 12 m wide
  double noise_probability = 0.15;  ///< max movable probability of forecast noise cells
  BevGrid grid;
};

struct SyntheticScene {
  PlanningScene scene;
  std::vector<SyntheticAgent> agents;
};

SyntheticScene makeSyntheticScene(const SyntheticSceneSpec& spec);

/// Sets cells whose centre lies in the rotated rectangle to max(cell, value).
void paintRectangle(BevArray& map, const BevGrid& grid, const Eigen::Vector2d& centre, double heading,
                    double length, double width, float value);

}  // namespace occ4d::planner
