#pragma once
// The slow, obvious planner cost the fast one (occ4d/planner/cost.hpp) is tested against
// (docs/STYLE.md: "a slow, obvious reference beside the fast path"). Per waypoint it rasterises the
// rotated footprint cell by cell: every cell of a box around the footprint's bounding circle,
// its centre tested against the closed rectangle, its value summed. Clearance is the minimum over
// every obstacle cell of the grid. No tables, no intervals, no early outs. It quantises movable
// probabilities as cost.hpp documents, so the two must agree to rounding (1e-9).

#include <algorithm>
#include <cmath>
#include <functional>

#include "occ4d/planner/cost.hpp"

namespace occ4d::planner::reference {

struct Rect {
  Eigen::Vector2d c;
  double heading, half_len, half_wid;
  bool contains(const Eigen::Vector2d& q) const {
    const Eigen::Vector2d d = q - c;
    const Eigen::Vector2d u(std::cos(heading), std::sin(heading)), n(-std::sin(heading), std::cos(heading));
    return std::fabs(d.dot(u)) <= half_len && std::fabs(d.dot(n)) <= half_wid;
  }
  double distanceTo(const Eigen::Vector2d& q) const {
    const Eigen::Vector2d d = q - c;
    const Eigen::Vector2d u(std::cos(heading), std::sin(heading)), n(-std::sin(heading), std::cos(heading));
    const double du = std::max(std::fabs(d.dot(u)) - half_len, 0.0);
    const double dn = std::max(std::fabs(d.dot(n)) - half_wid, 0.0);
    return std::sqrt(du * du + dn * dn);
  }
};

/// Sum of value(ix, iy) over the cells whose centre is in the rectangle; (ix, iy) may lie off the grid.
inline double rasterSum(const BevGrid& g, const Rect& r, const std::function<double(int, int)>& value) {
  const double reach = std::hypot(r.half_len, r.half_wid) + g.resolution;
  const Eigen::Vector2i lo = g.cellOf(r.c - Eigen::Vector2d(reach, reach));
  const Eigen::Vector2i hi = g.cellOf(r.c + Eigen::Vector2d(reach, reach));
  double sum = 0.0;
  for (int iy = lo.y(); iy <= hi.y(); ++iy)
    for (int ix = lo.x(); ix <= hi.x(); ++ix)
      if (r.contains(g.centerOf(ix, iy))) sum += value(ix, iy);
  return sum;
}

/// The map terms of one waypoint on one layer, weighted and clamped as documented in cost.hpp.
inline WaypointEvaluation waypointTerms(const BevGrid& g, const BevLayer& layer, const Waypoint& wp,
                                        double speed, const CostWeights& w, const PlannerParams& p,
                                        bool with_clearance = true) {
  const Eigen::Vector2d u(std::cos(wp.heading), std::sin(wp.heading));
  const Eigen::Vector2d c = wp.p_ego + p.footprint_forward_offset * u;
  const double a = 0.5 * p.ego_length, b = 0.5 * p.ego_width, m = p.safety_margin;
  // Footprint sums see movable probabilities at the documented 1/65535 resolution (cost.hpp).
  auto movable = [&](int ix, int iy) {
    return g.containsCell(ix, iy) ? quantizeProbability(layer.movable_prob(ix, iy)) / 65535.0 : 0.0;
  };
  auto driveable = [&](int ix, int iy) {
    return g.containsCell(ix, iy) &&
           double(layer.driveable_prob(ix, iy)) >= double(float(p.driveable_threshold));
  };
  auto headway = [&](int ix, int iy) { return driveable(ix, iy) ? movable(ix, iy) : 0.0; };
  // Off the grid is off-road; on it, a cell without road costs 1 where its ground is known and
  // unknown_road_cost where it is not (BevLayer::known_prob; empty = all known).
  auto known = [&](int ix, int iy) {
    return layer.known_prob.size() == 0 ||
           double(layer.known_prob(ix, iy)) >= double(float(p.driveable_threshold));
  };
  auto offroad = [&](int ix, int iy) {
    if (!g.containsCell(ix, iy)) return 1.0;
    return driveable(ix, iy) ? 0.0 : known(ix, iy) ? 1.0 : p.unknown_road_cost;
  };
  auto clamp = [&](double v) { return std::min(std::max(v, 0.0), p.term_clamp); };

  WaypointEvaluation e;
  e.t = wp.t;
  const double fp = rasterSum(g, {c, wp.heading, a, b}, movable);
  const double inflated = rasterSum(g, {c, wp.heading, a + m, b + m}, movable);
  auto obstacle = [&](int ix, int iy) {
    return g.containsCell(ix, iy) && double(layer.movable_prob(ix, iy)) >= p.collision_threshold ? 1.0 : 0.0;
  };
  const bool in_obstacle = rasterSum(g, {c, wp.heading, a, b}, obstacle) > 0.0;
  e.safety = clamp(w.safety * (fp + speed * inflated)) + (in_obstacle ? w.safety * p.collision_penalty : 0.0);
  e.headway = clamp(w.headway * rasterSum(g, {c + p.headway_distance * u, wp.heading, a, b}, headway));
  e.road = clamp(w.road * rasterSum(g, {c, wp.heading, a, b}, offroad));
  const Eigen::Vector2i cell = g.cellOf(wp.p_ego);
  e.volume =
      clamp(w.volume *
            (g.containsCell(cell.x(), cell.y()) ? double(layer.occupied_prob(cell.x(), cell.y())) : 0.0));

  if (!with_clearance) return e;
  double best = p.max_clearance;
  for (int iy = 0; iy < g.dims.y(); ++iy)
    for (int ix = 0; ix < g.dims.x(); ++ix)
      if (double(layer.movable_prob(ix, iy)) >= p.collision_threshold)
        best = std::min(best, Rect{c, wp.heading, a, b}.distanceTo(g.centerOf(ix, iy)));
  e.clearance = best;
  e.collision = best == 0.0;
  return e;
}

/// Map terms of a whole trajectory whose waypoint i lies on layers[i], plus the library's comfort
/// and progress (tested on their own against hand-computed values).
inline double totalCost(const PlanningScene& scene, const Trajectory& traj, const CostWeights& w,
                        const PlannerParams& p, const std::optional<Eigen::Vector2d>& v0_ego = std::nullopt) {
  double sum = 0.0;
  Eigen::Vector2d prev = Eigen::Vector2d::Zero();
  double prev_t = 0.0;
  for (size_t i = 0; i < traj.waypoints.size(); ++i) {
    const Waypoint& wp = traj.waypoints[i];
    const double speed = (wp.p_ego - prev).norm() / (wp.t - prev_t);
    const WaypointEvaluation e = waypointTerms(scene.grid, scene.layers[i], wp, speed, w, p, false);
    sum += e.safety + e.headway + e.road + e.volume;
    prev = wp.p_ego, prev_t = wp.t;
  }
  double comfort, progress;
  trajectoryTerms(traj, w, p, std::nullopt, &comfort, &progress, v0_ego);
  return sum + comfort + progress;
}

}  // namespace occ4d::planner::reference
