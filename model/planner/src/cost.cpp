// The occupancy-based cost (Drive-OccWorld "Occupancy-based Cost Function"; ST-P3 stp3/cost.py).
// Footprint sums are read from per-layer summed-area tables: a footprint costs one table lookup
// for its bounding box (most candidates are nowhere near an obstacle) and, only if that box is
// not empty, four lookups per cell row the rotated rectangle spans -- O(rows), not O(cells).

#include "occ4d/planner/cost.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occ4d::planner {
namespace {

// A box whose table sum is below this holds nothing: values are >= 0 and the table's rounding
// error at 200 x 200 cells is ~1e-11, so skipping changes a sum by less than this.
constexpr double kEmpty = 1e-9;

double clampTerm(double v, double hi) { return std::min(std::max(v, 0.0), hi); }

}  // namespace

std::optional<CostMaps> CostMaps::build(const PlanningScene& scene, const PlannerParams& params,
                                        std::string* error) {
  std::string why;
  if (!params.isValid(&why)) {
    if (error) *error = "invalid planner params: " + why;
    return std::nullopt;
  }
  if (!scene.isValid(&why)) {
    if (error) *error = "invalid scene: " + why;
    return std::nullopt;
  }
  if (int(scene.layers.size()) > params.max_layers) {
    if (error)
      *error = "scene has " + std::to_string(scene.layers.size()) + " layers, at most " +
               std::to_string(params.max_layers) + " are accepted";
    return std::nullopt;
  }
  CostMaps maps;
  maps.grid_ = scene.grid;
  const int nx = scene.grid.dims.x(), ny = scene.grid.dims.y();
  const float drive_thr = float(params.driveable_threshold);
  maps.layers_.resize(scene.layers.size());
  for (size_t j = 0; j < scene.layers.size(); ++j) {
    const BevLayer& in = scene.layers[j];
    Layer& l = maps.layers_[j];
    l.t = in.t;
    l.movable = in.movable_prob;
    l.volume = in.occupied_prob;
    const size_t W = size_t(nx) + 1;
    l.sat_movable.assign(W * (size_t(ny) + 1), 0.0);
    l.sat_headway.assign(W * (size_t(ny) + 1), 0.0);
    l.sat_offroad.assign(W * (size_t(ny) + 1), 0.0);
    // One pass builds all three tables: S(iy+1, ix+1) = S(iy, ix+1) + running row sum.
    for (int iy = 0; iy < ny; ++iy) {
      double rm = 0.0, rh = 0.0, ro = 0.0;
      const size_t above = size_t(iy) * W, row = above + W;
      for (int ix = 0; ix < nx; ++ix) {
        const double m = in.movable_prob(ix, iy);
        const bool drive = in.driveable_prob(ix, iy) >= drive_thr;
        rm += m;
        rh += drive ? m : 0.0;
        ro += drive ? 0.0 : 1.0;
        l.sat_movable[row + ix + 1] = l.sat_movable[above + ix + 1] + rm;
        l.sat_headway[row + ix + 1] = l.sat_headway[above + ix + 1] + rh;
        l.sat_offroad[row + ix + 1] = l.sat_offroad[above + ix + 1] + ro;
      }
    }
  }
  if (error) error->clear();
  return maps;
}

std::vector<double> CostMaps::layerTimes() const {
  std::vector<double> t;
  for (const Layer& l : layers_) t.push_back(l.t);
  return t;
}

double CostMaps::rectSum(const std::vector<double>& sat, int ix0, int ix1, int iy0, int iy1) const {
  const size_t W = size_t(grid_.dims.x()) + 1;
  return sat[size_t(iy1 + 1) * W + size_t(ix1 + 1)] - sat[size_t(iy0) * W + size_t(ix1 + 1)] -
         sat[size_t(iy1 + 1) * W + size_t(ix0)] + sat[size_t(iy0) * W + size_t(ix0)];
}

double CostMaps::footprintSum(const std::vector<double>& sat, const Eigen::Vector2d& c, double cos_h,
                              double sin_h, double a, double b, bool count_outside) const {
  const int nx = grid_.dims.x(), ny = grid_.dims.y();
  const double res = grid_.resolution, ox = grid_.origin.x(), oy = grid_.origin.y();
  const double ac = std::fabs(cos_h), as = std::fabs(sin_h);
  const double ext_x = a * ac + b * as, ext_y = a * as + b * ac;
  // Cells whose centre lies in the bounding box: centre = o + (i + 0.5) res.
  const int bx0 = int(std::ceil((c.x() - ext_x - ox) / res - 0.5));
  const int bx1 = int(std::floor((c.x() + ext_x - ox) / res - 0.5));
  const int by0 = int(std::ceil((c.y() - ext_y - oy) / res - 0.5));
  const int by1 = int(std::floor((c.y() + ext_y - oy) / res - 0.5));
  if (bx0 > bx1 || by0 > by1) return 0.0;
  const bool inside = bx0 >= 0 && by0 >= 0 && bx1 < nx && by1 < ny;
  if (!count_outside || inside) {
    const int cx0 = std::max(bx0, 0), cx1 = std::min(bx1, nx - 1);
    const int cy0 = std::max(by0, 0), cy1 = std::min(by1, ny - 1);
    if (cx0 > cx1 || cy0 > cy1) return 0.0;  // entirely off the grid, nothing counts
    if (rectSum(sat, cx0, cx1, cy0, cy1) <= kEmpty) return 0.0;
  }
  // Per cell row: the x interval where the row's centre line is inside both slabs of the
  // rectangle, |(q - c).u| <= a and |(q - c).n| <= b with u = (cos, sin), n = (-sin, cos).
  constexpr double kAxis = 1e-12;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double sum = 0.0;
  for (int iy = by0; iy <= by1; ++iy) {
    const double dy = oy + (iy + 0.5) * res - c.y();
    double lo1, hi1, lo2, hi2;
    if (ac > kAxis) {
      lo1 = (-a - dy * sin_h) / cos_h;
      hi1 = (a - dy * sin_h) / cos_h;
      if (lo1 > hi1) std::swap(lo1, hi1);
    } else if (std::fabs(dy * sin_h) <= a) {
      lo1 = -kInf, hi1 = kInf;
    } else {
      continue;
    }
    if (as > kAxis) {
      lo2 = (-b - dy * cos_h) / -sin_h;
      hi2 = (b - dy * cos_h) / -sin_h;
      if (lo2 > hi2) std::swap(lo2, hi2);
    } else if (std::fabs(dy * cos_h) <= b) {
      lo2 = -kInf, hi2 = kInf;
    } else {
      continue;
    }
    const double lo = std::max(lo1, lo2), hi = std::min(hi1, hi2);
    if (lo > hi) continue;
    const int ix0 = int(std::ceil((c.x() + lo - ox) / res - 0.5));
    const int ix1 = int(std::floor((c.x() + hi - ox) / res - 0.5));
    if (ix0 > ix1) continue;
    if (iy < 0 || iy >= ny) {
      if (count_outside) sum += double(ix1 - ix0 + 1);
      continue;
    }
    const int cx0 = std::max(ix0, 0), cx1 = std::min(ix1, nx - 1);
    const int in_grid = std::max(0, cx1 - cx0 + 1);
    if (count_outside) sum += double(ix1 - ix0 + 1 - in_grid);
    if (in_grid > 0) sum += rectSum(sat, cx0, cx1, iy, iy);
  }
  return sum;
}

void CostMaps::waypointTerms(size_t j, const Waypoint& wp, double speed, const CostWeights& w,
                             const PlannerParams& p, WaypointEvaluation* out) const {
  const Layer& l = layers_[j];
  const double ch = std::cos(wp.heading), sh = std::sin(wp.heading);
  const Eigen::Vector2d u(ch, sh);
  const Eigen::Vector2d c = wp.p_ego + p.footprint_forward_offset * u;
  const double a = 0.5 * p.ego_length, b = 0.5 * p.ego_width, m = p.safety_margin;
  out->t = wp.t;

  // Agent safety, ST-P3 SafetyCost: o_c(tau, t, 0) + o_c(tau, t, lambda) * v(tau, t). The
  // inflated footprint contains the footprint, so an empty inflated sum settles both.
  double safety = 0.0;
  if (w.safety > 0.0) {
    const double inflated = footprintSum(l.sat_movable, c, ch, sh, a + m, b + m, false);
    if (inflated > kEmpty) {
      const double fp = footprintSum(l.sat_movable, c, ch, sh, a, b, false);
      safety = fp + speed * inflated;
    }
  }
  out->safety = clampTerm(w.safety * safety, p.term_clamp);

  // Headway, ST-P3 HeadwayCost: movable occupancy on driveable area, the footprint moved ahead.
  out->headway = 0.0;
  if (w.headway > 0.0) {
    const Eigen::Vector2d ahead = c + p.headway_distance * u;
    out->headway = clampTerm(w.headway * footprintSum(l.sat_headway, ahead, ch, sh, a, b, false), p.term_clamp);
  }

  // Road safety, ST-P3 Rule: footprint cells not on the driveable surface (off the grid included).
  out->road = 0.0;
  if (w.road > 0.0) out->road = clampTerm(w.road * footprintSum(l.sat_offroad, c, ch, sh, a, b, true), p.term_clamp);

  // Volume, ST-P3 Cost_Volume: the cost map at the waypoint's cell.
  const Eigen::Vector2i cell = grid_.cellOf(wp.p_ego);
  const double v = grid_.containsCell(cell.x(), cell.y()) ? double(l.volume(cell.x(), cell.y())) : 0.0;
  out->volume = clampTerm(w.volume * v, p.term_clamp);
}

void CostMaps::collisionAndClearance(size_t j, const Waypoint& wp, const PlannerParams& p,
                                     WaypointEvaluation* out) const {
  const Layer& l = layers_[j];
  const double ch = std::cos(wp.heading), sh = std::sin(wp.heading);
  const Eigen::Vector2d u(ch, sh), n(-sh, ch);
  const Eigen::Vector2d c = wp.p_ego + p.footprint_forward_offset * u;
  const double a = 0.5 * p.ego_length, b = 0.5 * p.ego_width;
  // Only cells within max_clearance of the rectangle can matter: search its bounding disc.
  const double r = std::hypot(a, b) + p.max_clearance;
  const Eigen::Vector2i lo = grid_.cellOf(c - Eigen::Vector2d(r, r));
  const Eigen::Vector2i hi = grid_.cellOf(c + Eigen::Vector2d(r, r));
  const int ix0 = std::max(lo.x(), 0), ix1 = std::min(hi.x(), grid_.dims.x() - 1);
  const int iy0 = std::max(lo.y(), 0), iy1 = std::min(hi.y(), grid_.dims.y() - 1);
  double best = p.max_clearance;
  for (int iy = iy0; iy <= iy1; ++iy) {
    for (int ix = ix0; ix <= ix1; ++ix) {
      if (double(l.movable(ix, iy)) < p.collision_threshold) continue;
      const Eigen::Vector2d d = grid_.centerOf(ix, iy) - c;
      const double du = std::max(std::fabs(d.dot(u)) - a, 0.0), dn = std::max(std::fabs(d.dot(n)) - b, 0.0);
      best = std::min(best, std::hypot(du, dn));
    }
  }
  out->clearance = best;
  out->collision = best == 0.0;
}

void trajectoryTerms(const Trajectory& traj, const CostWeights& w, const PlannerParams& p,
                     const std::optional<Eigen::Vector2d>& target_ego, double* comfort, double* progress) {
  const auto& wps = traj.waypoints;
  const size_t n = wps.size();
  // ST-P3 Comfort: finite-difference velocities from the origin, accelerations from i >= 1,
  // jerk from i >= 2; the maxima above the limits are squared.
  double max_lat = 0.0, max_lon = 0.0, max_jerk = 0.0;
  Eigen::Vector2d prev_p = Eigen::Vector2d::Zero(), prev_v = Eigen::Vector2d::Zero();
  double prev_t = 0.0, prev_dt = 0.0, prev_speed = 0.0, prev_acc = 0.0;
  double max_x = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < n; ++i) {
    const double dt = wps[i].t - prev_t;
    const Eigen::Vector2d v = (wps[i].p_ego - prev_p) / dt;
    const double speed = v.norm();
    if (i >= 1) {
      const double dta = 0.5 * (dt + prev_dt);
      const Eigen::Vector2d acc = (v - prev_v) / dta;
      max_lon = std::max(max_lon, std::fabs(acc.x()));
      max_lat = std::max(max_lat, std::fabs(acc.y()));
      const double eacc = (speed - prev_speed) / dta;
      if (i >= 2) max_jerk = std::max(max_jerk, std::fabs(eacc - prev_acc) / dta);
      prev_acc = eacc;
    }
    max_x = std::max(max_x, wps[i].p_ego.x());
    prev_p = wps[i].p_ego, prev_v = v, prev_t = wps[i].t, prev_dt = dt, prev_speed = speed;
  }
  const double lat = std::clamp(max_lat - p.comfort_max_lat_acc, 0.0, 30.0);
  const double lon = std::clamp(max_lon - p.comfort_max_lon_acc, 0.0, 30.0);
  const double jerk = std::clamp(max_jerk - p.comfort_max_jerk, 0.0, 20.0);
  *comfort = clampTerm(w.comfort * (lat * lat + lon * lon + jerk * jerk), p.term_clamp);

  // ST-P3 Progress: reward the furthest forward reach, penalise the final distance to a target.
  double pr = 0.0;
  if (n > 0) {
    pr = -max_x;
    if (target_ego) pr += (wps.back().p_ego - *target_ego).squaredNorm();
  }
  *progress = std::clamp(w.progress * pr, -p.term_clamp, p.term_clamp);
}

TrajectoryEvaluation evaluateTrajectory(const CostMaps& maps, const Trajectory& traj,
                                        const std::vector<size_t>& layer_of, const CostWeights& w,
                                        const PlannerParams& p, const std::optional<Eigen::Vector2d>& target_ego,
                                        bool with_clearance) {
  TrajectoryEvaluation e;
  e.trajectory = traj;
  e.waypoints.resize(traj.waypoints.size());
  Eigen::Vector2d prev = Eigen::Vector2d::Zero();
  double prev_t = 0.0;
  for (size_t i = 0; i < traj.waypoints.size(); ++i) {
    const Waypoint& wp = traj.waypoints[i];
    const double speed = (wp.p_ego - prev).norm() / (wp.t - prev_t);
    WaypointEvaluation& we = e.waypoints[i];
    maps.waypointTerms(layer_of[i], wp, speed, w, p, &we);
    if (with_clearance) {
      maps.collisionAndClearance(layer_of[i], wp, p, &we);
      if (we.collision && !e.first_collision_t) e.first_collision_t = wp.t;
    }
    e.cost.safety += we.safety;
    e.cost.headway += we.headway;
    e.cost.road += we.road;
    e.cost.volume += we.volume;
    prev = wp.p_ego, prev_t = wp.t;
  }
  trajectoryTerms(traj, w, p, target_ego, &e.cost.comfort, &e.cost.progress);
  return e;
}

}  // namespace occ4d::planner
