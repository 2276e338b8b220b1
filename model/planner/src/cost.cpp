// The occupancy-based cost (Drive-OccWorld "Occupancy-based Cost Function"; ST-P3 stp3/cost.py).
// Footprint sums are read from per-layer summed-area tables of exact integers: a footprint costs
// one table lookup for its bounding box (most candidates are nowhere near an obstacle) and, only
// if that box is not empty, four lookups per cell row the rotated rectangle spans -- O(rows), not
// O(cells).

#include "occ4d/planner/cost.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

namespace occ4d::planner {
namespace {

constexpr double kQuantum = 1.0 / 65535.0;
// Footprint boxes must hold fewer cells than this for the modular tables to be exact.
constexpr int64_t kMaxBoxCells = 65535;

double clampTerm(double v, double hi) { return std::min(std::max(v, 0.0), hi); }

}  // namespace

namespace {

// Cell index ranges, in the unbounded lattice of the grid, of the centres inside a box.
struct Box {
  int x0, x1, y0, y1;
  bool empty() const { return x0 > x1 || y0 > y1; }
};

struct Geometry {
  int nx, ny;
  double res, inv_res, ox, oy;
  explicit Geometry(const BevGrid& g) : Geometry(g, 1.0 / g.resolution) {}
  // With the inverse resolution at hand (CostMaps keeps it): no division per call.
  Geometry(const BevGrid& g, double inverse_resolution)
      : nx(g.dims.x()),
        ny(g.dims.y()),
        res(g.resolution),
        inv_res(inverse_resolution),
        ox(g.origin.x()),
        oy(g.origin.y()) {}
  // Cells whose centre o + (i + 0.5) res lies in [lo, hi].
  int firstX(double x) const { return ceilInt((x - ox) * inv_res - 0.5); }
  int lastX(double x) const { return floorInt((x - ox) * inv_res - 0.5); }
  int firstY(double y) const { return ceilInt((y - oy) * inv_res - 0.5); }
  int lastY(double y) const { return floorInt((y - oy) * inv_res - 0.5); }
  // Without SSE4.1 std::floor is a libm call; these are exact for |v| < 1e9 (clamped beyond,
  // far outside any grid).
  static int floorInt(double v) {
    v = std::min(std::max(v, -1e9), 1e9);
    const int i = int(v);
    return i - (v < double(i));
  }
  static int ceilInt(double v) {
    v = std::min(std::max(v, -1e9), 1e9);
    const int i = int(v);
    return i + (v > double(i));
  }
  bool inside(const Box& b) const { return b.x0 >= 0 && b.y0 >= 0 && b.x1 < nx && b.y1 < ny; }
  Box clip(const Box& b) const {
    return {std::max(b.x0, 0), std::min(b.x1, nx - 1), std::max(b.y0, 0), std::min(b.y1, ny - 1)};
  }
};

// The rotated rectangle (centre c, unit heading (ch, sh), half sizes a, b).
struct Rect {
  double cx, cy, ch, sh, a, b;
  [[gnu::always_inline]] Box bounds(const Geometry& g) const {
    const double ex = a * std::fabs(ch) + b * std::fabs(sh), ey = a * std::fabs(sh) + b * std::fabs(ch);
    return {g.firstX(cx - ex), g.lastX(cx + ex), g.firstY(cy - ey), g.lastY(cy + ey)};
  }
};

// Calls f(iy, ix0, ix1) for every cell row whose centre line crosses the rectangle, with the
// (unclipped) range of cells whose centre is inside: the intersection of the two slabs
// |(q - c).u| <= a and |(q - c).n| <= b, u = (ch, sh), n = (-sh, ch), along the row.
template <typename F>
void forEachRow(const Geometry& g, const Rect& r, const Box& bounds, F&& f) {
  // Along the row y = y0, with dy = y0 - cy, the slab |(q - c).u| <= a is the x interval
  // (x - cx) in [-a / |ch|, a / |ch|] - dy sh / ch, and |(q - c).n| <= b is
  // [-b / |sh|, b / |sh|] + dy ch / sh. Both are linear in dy, so per row they cost an addition;
  // everything is kept in cell units.
  constexpr double kAxis = 1e-12;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const bool slab_u = std::fabs(r.ch) > kAxis, slab_n = std::fabs(r.sh) > kAxis;
  const double e1 = slab_u ? r.a / std::fabs(r.ch) * g.inv_res : kInf;
  const double e2 = slab_n ? r.b / std::fabs(r.sh) * g.inv_res : kInf;
  const double k1 = slab_u ? -r.sh / r.ch : 0.0, k2 = slab_n ? r.ch / r.sh : 0.0;
  const double base = (r.cx - g.ox) * g.inv_res - 0.5;  // cell coordinate of the centre line
  const double dy0 = g.oy + (bounds.y0 + 0.5) * g.res - r.cy;
  double m1 = k1 * dy0 * g.inv_res, m2 = k2 * dy0 * g.inv_res;
  const double step1 = k1, step2 = k2;  // d(dy) = res, in cell units: k * res / res
  double dy = dy0;
  // A non-empty row range lies inside the rectangle, within about its size of the centre: with
  // the centre inside +-1e8 cells, base + lo and base + hi convert to int without the clamps of
  // Geometry's floor and ceil (a third of this loop's instructions). Farther centres take them.
  const bool near = std::fabs(base) < 1e8 && r.a + r.b < 1e6 * g.res;
  for (int iy = bounds.y0; iy <= bounds.y1; ++iy, m1 += step1, m2 += step2, dy += g.res) {
    if (!slab_u && std::fabs(dy * r.sh) > r.a) continue;
    if (!slab_n && std::fabs(dy * r.ch) > r.b) continue;
    const double lo = std::max(m1 - e1, m2 - e2), hi = std::min(m1 + e1, m2 + e2);
    if (lo > hi) continue;
    int ix0, ix1;
    if (near) {
      const double vlo = base + lo, vhi = base + hi;
      const int i0 = int(vlo), i1 = int(vhi);
      ix0 = i0 + (vlo > double(i0));
      ix1 = i1 - (vhi < double(i1));
    } else {
      ix0 = Geometry::ceilInt(base + lo);
      ix1 = Geometry::floorInt(base + hi);
    }
    if (ix0 <= ix1) f(iy, ix0, ix1);
  }
}

// Sum of one table channel over the cells [ix0, ix1] x [iy0, iy1] (inside the grid).
// Modular arithmetic in the channel's width: exact whenever the true sum fits in it.
template <auto channel, typename SatT>
inline uint32_t boxSum(const SatT* sat, size_t W, int ix0, int ix1, int iy0, int iy1) {
  using T = std::remove_cv_t<std::remove_reference_t<decltype(sat->*channel)>>;
  const SatT* lo = sat + size_t(iy0) * W;
  const SatT* hi = sat + size_t(iy1 + 1) * W;
  const uint32_t v = uint32_t(hi[ix1 + 1].*channel) - uint32_t(lo[ix1 + 1].*channel) -
                     uint32_t(hi[ix0].*channel) + uint32_t(lo[ix0].*channel);
  return uint32_t(T(v));
}

}  // namespace

StatusOr<CostMaps> CostMaps::build(const PlanningScene& scene, const PlannerParams& params) {
  if (const Status st = params.isValid(); !st.ok())
    return Status::error("invalid planner params: " + st.message);
  // Structure first (cheap); the values are checked in the same pass that builds the tables,
  // and only a failure pays for PlanningScene::isValid's message.
  auto invalid = [&]() -> StatusOr<CostMaps> {
    // For its message only: a check here already failed.
    return Status::error("invalid scene: " + scene.isValid().message);
  };
  if (!scene.grid.isValid().ok() || scene.layers.empty()) return invalid();
  for (size_t j = 0; j < scene.layers.size(); ++j) {
    const BevLayer& l = scene.layers[j];
    const Eigen::Index nx = scene.grid.dims.x(), ny = scene.grid.dims.y();
    if (!std::isfinite(l.t) || l.t <= (j == 0 ? 0.0 : scene.layers[j - 1].t)) return invalid();
    for (const BevArray* a : {&l.movable_prob, &l.driveable_prob, &l.occupied_prob})
      if (a->rows() != nx || a->cols() != ny) return invalid();
    if (l.known_prob.size() != 0 && (l.known_prob.rows() != nx || l.known_prob.cols() != ny))
      return invalid();
  }
  if (int(scene.layers.size()) > params.max_layers) {
    return Status::error("scene has " + std::to_string(scene.layers.size()) + " layers, at most " +
                         std::to_string(params.max_layers) + " are accepted");
  }
  {
    // The largest box a footprint sum reads: the inflated footprint (or the plain one, ahead).
    const double half_diag = std::hypot(0.5 * params.ego_length + params.safety_margin,
                                        0.5 * params.ego_width + params.safety_margin);
    const double side = 2.0 * half_diag / scene.grid.resolution + 2.0;
    if (side * side >= double(kMaxBoxCells)) {
      return Status::error("BEV resolution " + std::to_string(scene.grid.resolution) +
                           " m is too fine for the ego footprint (a footprint box would exceed 65535 cells)");
    }
  }
  CostMaps maps;
  maps.grid_ = scene.grid;
  maps.inv_resolution_ = 1.0 / scene.grid.resolution;
  const int nx = scene.grid.dims.x(), ny = scene.grid.dims.y();
  const float drive_thr = float(params.driveable_threshold);
  // The float threshold with the same outcome as the collision flag's double(M) >= threshold: the
  // smallest float not below it (a float compare keeps the loop vectorisable).
  float obstacle_thr = float(params.collision_threshold);
  if (double(obstacle_thr) < params.collision_threshold)
    obstacle_thr = std::nextafter(obstacle_thr, std::numeric_limits<float>::infinity());
  const size_t W = size_t(nx) + 1;
  maps.layers_.resize(scene.layers.size());
  for (size_t j = 0; j < scene.layers.size(); ++j) {
    const BevLayer& in = scene.layers[j];
    Layer& l = maps.layers_[j];
    l.t = in.t;
    l.movable = in.movable_prob;
    l.volume = in.occupied_prob;
    // Road for the learned scorer's probes: 1 driveable, 0 known other ground, 0.5 unknown.
    {
      BevArray known_ground = BevArray::Zero(nx, ny);
      if (in.known_prob.size() != 0)
        known_ground =
            (in.known_prob >= drive_thr).select(BevArray::Zero(nx, ny), BevArray::Constant(nx, ny, 0.5f));
      l.road = (in.driveable_prob >= drive_thr).select(BevArray::Ones(nx, ny), known_ground);
    }
    bool ok = true;
    const float* vol = l.volume.data();
    for (Eigen::Index i = 0; i < l.volume.size(); ++i) ok &= (vol[i] >= 0.0f) & (vol[i] <= 1.0f);
    Sat* sat = new Sat[W * (size_t(ny) + 1)];
    l.sat.reset(sat);
    std::fill(sat, sat + W, Sat{0, 0, 0, 0});
    ObstacleSat* obs = new ObstacleSat[W * (size_t(ny) + 1)];
    l.obstacles.reset(obs);
    std::fill(obs, obs + W, ObstacleSat{0});
    const bool all_known = in.known_prob.size() == 0;
    // One pass builds the four tables, S(iy+1, ix+1) = S(iy, ix+1) + running row sum, and checks
    // that M and D are probabilities (NaN fails both comparisons).
    for (int iy = 0; iy < ny; ++iy) {
      Sat run{0, 0, 0, 0};
      uint16_t run_obstacle = 0;
      const Sat* above = sat + size_t(iy) * W + 1;
      Sat* row = sat + size_t(iy + 1) * W;
      row[0] = Sat{0, 0, 0, 0};
      ++row;
      const ObstacleSat* obs_above = obs + size_t(iy) * W + 1;
      ObstacleSat* obs_row = obs + size_t(iy + 1) * W;
      obs_row[0] = ObstacleSat{0};
      ++obs_row;
      const float* m = in.movable_prob.data() + size_t(iy) * nx;
      const float* d = in.driveable_prob.data() + size_t(iy) * nx;
      const float* k = all_known ? nullptr : in.known_prob.data() + size_t(iy) * nx;
      for (int ix = 0; ix < nx; ++ix) {
        ok &= (m[ix] >= 0.0f) & (m[ix] <= 1.0f) & (d[ix] >= 0.0f) & (d[ix] <= 1.0f);
        if (k) ok &= (k[ix] >= 0.0f) & (k[ix] <= 1.0f);
        const uint32_t q = quantizeProbability(m[ix] > 0.0f ? std::min(m[ix], 1.0f) : 0.0f);  // NaN -> 0
        const bool drive = d[ix] >= drive_thr;
        const bool known = !k || k[ix] >= drive_thr;
        run.movable += q;
        run.headway += drive ? q : 0u;
        run.offroad = uint16_t(run.offroad + (!drive && known ? 1u : 0u));
        run.unknown = uint16_t(run.unknown + (!drive && !known ? 1u : 0u));
        run_obstacle = uint16_t(run_obstacle + (m[ix] >= obstacle_thr ? 1u : 0u));
        row[ix].movable = above[ix].movable + run.movable;
        row[ix].headway = above[ix].headway + run.headway;
        row[ix].offroad = uint16_t(above[ix].offroad + run.offroad);
        row[ix].unknown = uint16_t(above[ix].unknown + run.unknown);
        obs_row[ix].count = uint16_t(obs_above[ix].count + run_obstacle);
      }
    }
    if (!ok) return invalid();
  }
  return maps;
}

std::vector<double> CostMaps::layerTimes() const {
  std::vector<double> t;
  for (const Layer& l : layers_) t.push_back(l.t);
  return t;
}

void CostMaps::waypointTerms(size_t j, const Waypoint& wp, double speed, const CostWeights& w,
                             const PlannerParams& p, WaypointEvaluation* out) const {
  waypointTerms(j, wp.p_ego.x(), wp.p_ego.y(), std::cos(wp.heading), std::sin(wp.heading), speed, w, p, out);
  out->t = wp.t;
}

WaypointMeasures CostMaps::waypointMeasures(size_t j, double x, double y, double ch, double sh,
                                            const PlannerParams& p) const {
  return measure(j, x, y, ch, sh, p, Needs{});
}

void CostMaps::waypointTerms(size_t j, double x, double y, double ch, double sh, double speed,
                             const CostWeights& w, const PlannerParams& p, WaypointEvaluation* out) const {
  Needs need;
  need.safety = w.safety > 0.0;
  need.road = w.road > 0.0;
  need.headway = w.headway > 0.0;
  need.obstacle = need.safety && p.collision_penalty > 0.0;
  const WaypointMeasures m = measure(j, x, y, ch, sh, p, need);
  // The collision penalty stands outside the clamp: a waypoint in an obstacle must cost more than
  // any number of clamped near misses.
  out->safety = need.safety ? clampTerm(w.safety * (m.movable + speed * m.margin), p.term_clamp) +
                                  (m.obstacle > 0 && need.obstacle ? w.safety * p.collision_penalty : 0.0)
                            : 0.0;
  out->road =
      need.road ? clampTerm(w.road * (m.offroad + p.unknown_road_cost * m.unknown), p.term_clamp) : 0.0;
  out->headway = clampTerm(w.headway * m.headway, p.term_clamp);
  out->volume = clampTerm(w.volume * m.volume, p.term_clamp);
}

// The footprint F, F inflated by the margin and F moved headway_distance ahead, read from the
// tables of layer j. Every sum starts from its bounding box: an empty box settles it in 4 lookups.
WaypointMeasures CostMaps::measure(size_t j, double x, double y, double ch, double sh, const PlannerParams& p,
                                   const Needs& need) const {
  const Layer& l = layers_[j];
  const BevGrid& grid = grid_;
  const Geometry g(grid, inv_resolution_);
  const double cx = x + p.footprint_forward_offset * ch;
  const double cy = y + p.footprint_forward_offset * sh;
  const double a = 0.5 * p.ego_length, b = 0.5 * p.ego_width, mg = p.safety_margin;

  const Rect fp{cx, cy, ch, sh, a, b};
  const Rect inflated{cx, cy, ch, sh, a + mg, b + mg};
  const Rect ahead{cx + p.headway_distance * ch, cy + p.headway_distance * sh, ch, sh, a, b};
  const Box fp_box = fp.bounds(g);

  const Sat* sat = l.sat.get();
  const size_t W = size_t(g.nx) + 1;
  auto movable = [&](int x0, int x1, int y0, int y1) {
    return boxSum<&Sat::movable>(sat, W, x0, x1, y0, y1);
  };
  auto headway = [&](int x0, int x1, int y0, int y1) {
    return boxSum<&Sat::headway>(sat, W, x0, x1, y0, y1);
  };
  auto offroad = [&](int x0, int x1, int y0, int y1) {
    return boxSum<&Sat::offroad>(sat, W, x0, x1, y0, y1);
  };
  auto unknown = [&](int x0, int x1, int y0, int y1) {
    return boxSum<&Sat::unknown>(sat, W, x0, x1, y0, y1);
  };
  const ObstacleSat* obs = l.obstacles.get();
  auto obstacle = [&](int x0, int x1, int y0, int y1) {
    return boxSum<&ObstacleSat::count>(obs, W, x0, x1, y0, y1);
  };

  // Agent safety, ST-P3 SafetyCost: o_c(tau, t, 0) + o_c(tau, t, lambda) * v(tau, t). The
  // inflated footprint contains the footprint, so an empty inflated box settles both.
  bool need_fp_movable = false;
  uint64_t inflated_sum = 0;
  if (need.safety) {
    const Box box = inflated.bounds(g), c = g.clip(box);
    if (!c.empty() && movable(c.x0, c.x1, c.y0, c.y1) > 0) {
      need_fp_movable = true;
      forEachRow(g, inflated, box, [&](int iy, int ix0, int ix1) {
        if (iy < 0 || iy >= g.ny) return;
        const int x0 = std::max(ix0, 0), x1 = std::min(ix1, g.nx - 1);
        if (x0 <= x1) inflated_sum += movable(x0, x1, iy, iy);
      });
    }
  }
  // Road safety, ST-P3 Rule: footprint cells not on the driveable surface (off the grid
  // included), split into known off-road ground and unknown ground.
  bool need_fp_road = false;
  if (need.road) {
    const Box c = g.clip(fp_box);
    need_fp_road =
        !g.inside(fp_box) ||
        (!c.empty() && (offroad(c.x0, c.x1, c.y0, c.y1) > 0 || unknown(c.x0, c.x1, c.y0, c.y1) > 0));
  }
  // One pass over the footprint's rows serves every term that reads it.
  uint64_t fp_movable = 0, fp_offroad = 0, fp_unknown = 0, fp_obstacle = 0;
  if (need_fp_movable || need_fp_road) {
    forEachRow(g, fp, fp_box, [&](int iy, int ix0, int ix1) {
      if (iy < 0 || iy >= g.ny) {
        fp_offroad += uint64_t(ix1 - ix0 + 1);
        return;
      }
      const int x0 = std::max(ix0, 0), x1 = std::min(ix1, g.nx - 1);
      const int in_grid = std::max(0, x1 - x0 + 1);
      fp_offroad += uint64_t(ix1 - ix0 + 1 - in_grid);
      if (in_grid > 0) {
        if (need_fp_movable) {
          fp_movable += movable(x0, x1, iy, iy);
          if (need.obstacle) fp_obstacle += obstacle(x0, x1, iy, iy);
        }
        if (need_fp_road) {
          fp_offroad += offroad(x0, x1, iy, iy);
          fp_unknown += unknown(x0, x1, iy, iy);
        }
      }
    });
  }
  WaypointMeasures m;
  m.movable = kQuantum * double(fp_movable);
  m.margin = kQuantum * double(inflated_sum);
  m.offroad = double(fp_offroad);
  m.unknown = double(fp_unknown);
  m.obstacle = double(fp_obstacle);

  // Headway, ST-P3 HeadwayCost: movable occupancy on driveable area, the footprint moved ahead.
  uint64_t headway_sum = 0;
  if (need.headway) {
    const Box box = ahead.bounds(g), c = g.clip(box);
    if (!c.empty() && headway(c.x0, c.x1, c.y0, c.y1) > 0) {
      forEachRow(g, ahead, box, [&](int iy, int ix0, int ix1) {
        if (iy < 0 || iy >= g.ny) return;
        const int x0 = std::max(ix0, 0), x1 = std::min(ix1, g.nx - 1);
        if (x0 <= x1) headway_sum += headway(x0, x1, iy, iy);
      });
    }
  }
  m.headway = kQuantum * double(headway_sum);

  // Volume, ST-P3 Cost_Volume: the cost map at the waypoint's cell.
  const int vx = Geometry::floorInt((x - g.ox) * g.inv_res), vy = Geometry::floorInt((y - g.oy) * g.inv_res);
  m.volume = grid.containsCell(vx, vy) ? double(l.volume(vx, vy)) : 0.0;
  return m;
}

bool CostMaps::coversObstacle(size_t j, double cx, double cy, double ch, double sh, double half_length,
                              double half_width) const {
  const Geometry g(grid_, inv_resolution_);
  const Rect r{cx, cy, ch, sh, half_length, half_width};
  const Box box = r.bounds(g), c = g.clip(box);
  const ObstacleSat* obs = layers_[j].obstacles.get();
  const size_t W = size_t(g.nx) + 1;
  if (c.empty() || boxSum<&ObstacleSat::count>(obs, W, c.x0, c.x1, c.y0, c.y1) == 0) return false;
  bool hit = false;
  forEachRow(g, r, box, [&](int iy, int ix0, int ix1) {
    if (hit || iy < 0 || iy >= g.ny) return;
    const int x0 = std::max(ix0, 0), x1 = std::min(ix1, g.nx - 1);
    if (x0 <= x1 && boxSum<&ObstacleSat::count>(obs, W, x0, x1, iy, iy) > 0) hit = true;
  });
  return hit;
}

bool CostMaps::obstacleInSquare(size_t j, double x, double y, double half_side) const {
  const Geometry g(grid_, inv_resolution_);
  const Box c = g.clip(
      {g.firstX(x - half_side), g.lastX(x + half_side), g.firstY(y - half_side), g.lastY(y + half_side)});
  return !c.empty() && boxSum<&ObstacleSat::count>(layers_[j].obstacles.get(), size_t(g.nx) + 1, c.x0, c.x1,
                                                   c.y0, c.y1) > 0;
}

bool CostMaps::footprintCoversObstacle(size_t j, double x, double y, double ch, double sh,
                                       const PlannerParams& p) const {
  // measure() counts the footprint's obstacle cells only when the inflated footprint's box holds
  // movable probability (an obstacle cell whose q(M) rounds to 0 is not counted there); the same
  // gate here keeps the two equal for any collision_threshold. From 1 / 65535 on, an obstacle
  // cell has q(M) >= 1 and opens the gate itself, so the gate cannot change the answer.
  const double cx = x + p.footprint_forward_offset * ch, cy = y + p.footprint_forward_offset * sh;
  const double a = 0.5 * p.ego_length, b = 0.5 * p.ego_width, mg = p.safety_margin;
  if (p.collision_threshold < 1.0 / 65535.0) {
    const Layer& l = layers_[j];
    const Geometry g(grid_, inv_resolution_);
    const size_t W = size_t(g.nx) + 1;
    const Box c = g.clip(Rect{cx, cy, ch, sh, a + mg, b + mg}.bounds(g));
    if (c.empty() || boxSum<&Sat::movable>(l.sat.get(), W, c.x0, c.x1, c.y0, c.y1) == 0) return false;
  }
  return coversObstacle(j, cx, cy, ch, sh, a, b);
}

void CostMaps::collisionAndClearance(size_t j, const Waypoint& wp, const PlannerParams& p,
                                     WaypointEvaluation* out) const {
  const Layer& l = layers_[j];
  const double ch = std::cos(wp.heading), sh = std::sin(wp.heading);
  const Eigen::Vector2d u(ch, sh), n(-sh, ch);
  const Eigen::Vector2d c = wp.p_ego + p.footprint_forward_offset * u;
  const double a = 0.5 * p.ego_length, b = 0.5 * p.ego_width;
  // Only cells within max_clearance of the rectangle can matter: search its bounding square,
  // and not at all when the table says it holds no obstacle.
  const double r = std::hypot(a, b) + p.max_clearance;
  const Eigen::Vector2i lo = grid_.cellOf(c - Eigen::Vector2d(r, r));
  const Eigen::Vector2i hi = grid_.cellOf(c + Eigen::Vector2d(r, r));
  const int ix0 = std::max(lo.x(), 0), ix1 = std::min(hi.x(), grid_.dims.x() - 1);
  const int iy0 = std::max(lo.y(), 0), iy1 = std::min(hi.y(), grid_.dims.y() - 1);
  double best = p.max_clearance;
  // Prefilter: the obstacle table counts the cells the loop below looks for (exact while the
  // window has fewer than 65536 cells; larger windows are always searched).
  const bool small = int64_t(ix1 - ix0 + 1) * int64_t(iy1 - iy0 + 1) < kMaxBoxCells;
  const bool maybe = ix0 <= ix1 && iy0 <= iy1 &&
                     (!small || boxSum<&ObstacleSat::count>(l.obstacles.get(), size_t(grid_.dims.x()) + 1,
                                                            ix0, ix1, iy0, iy1) > 0);
  if (maybe) {
    for (int iy = iy0; iy <= iy1; ++iy) {
      for (int ix = ix0; ix <= ix1; ++ix) {
        if (double(l.movable(ix, iy)) < p.collision_threshold) continue;
        const Eigen::Vector2d d = grid_.centerOf(ix, iy) - c;
        const double du = std::max(std::fabs(d.dot(u)) - a, 0.0), dn = std::max(std::fabs(d.dot(n)) - b, 0.0);
        best = std::min(best, std::hypot(du, dn));
      }
    }
  }
  out->clearance = best;
  out->collision = best == 0.0;
}

void trajectoryTerms(const Trajectory& traj, const CostWeights& w, const PlannerParams& p,
                     const std::optional<Eigen::Vector2d>& target_ego, double* comfort, double* progress,
                     const std::optional<Eigen::Vector2d>& present_velocity_ego) {
  const auto& wps = traj.waypoints;
  const size_t n = wps.size();
  // ST-P3 Comfort: finite-difference velocities from the origin, accelerations from i >= 1,
  // jerk from i >= 2; the maxima above the limits are squared. A known present velocity acts as
  // the velocity of a step before the first, so accelerations start at i = 0 and jerk at i = 1.
  const bool v0 = present_velocity_ego.has_value();
  double max_lat = 0.0, max_lon = 0.0, max_jerk = 0.0;
  Eigen::Vector2d prev_p = Eigen::Vector2d::Zero(),
                  prev_v = v0 ? *present_velocity_ego : Eigen::Vector2d::Zero();
  double prev_t = 0.0, prev_dt = n > 0 ? wps[0].t : 0.0, prev_speed = prev_v.norm(), prev_acc = 0.0;
  double max_x = -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < n; ++i) {
    const double dt = wps[i].t - prev_t;
    const Eigen::Vector2d v = (wps[i].p_ego - prev_p) / dt;
    const double speed = v.norm();
    if (i >= 1 || v0) {
      const double dta = 0.5 * (dt + prev_dt);
      const Eigen::Vector2d acc = (v - prev_v) / dta;
      max_lon = std::max(max_lon, std::fabs(acc.x()));
      max_lat = std::max(max_lat, std::fabs(acc.y()));
      const double eacc = (speed - prev_speed) / dta;
      if (i >= (v0 ? 1u : 2u)) max_jerk = std::max(max_jerk, std::fabs(eacc - prev_acc) / dta);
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
                                        const PlannerParams& p,
                                        const std::optional<Eigen::Vector2d>& target_ego, bool with_clearance,
                                        const std::optional<Eigen::Vector2d>& present_velocity_ego) {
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
  trajectoryTerms(traj, w, p, target_ego, &e.cost.comfort, &e.cost.progress, present_velocity_ego);
  return e;
}

}  // namespace occ4d::planner
