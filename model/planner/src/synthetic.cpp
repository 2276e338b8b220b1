#include "occ4d/planner/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace occ4d::planner {
namespace {
class Uniform {
 public:
  explicit Uniform(uint64_t seed) : rng_(seed) {}
  double operator()(double lo, double hi) { return lo + (hi - lo) * (double(rng_() >> 11) * 0x1.0p-53); }

 private:
  std::mt19937_64 rng_;
};
}  // namespace

double SyntheticAgent::heading() const {
  return v_ego.norm() > 1e-9 ? std::atan2(v_ego.y(), v_ego.x()) : 0.0;
}

void paintRectangle(BevArray& map, const BevGrid& g, const Eigen::Vector2d& c, double heading, double length,
                    double width, float value) {
  const Eigen::Vector2d u(std::cos(heading), std::sin(heading)), n(-std::sin(heading), std::cos(heading));
  const double reach = std::hypot(length, width) / 2 + g.resolution;
  const Eigen::Vector2i lo = g.cellOf(c - Eigen::Vector2d(reach, reach));
  const Eigen::Vector2i hi = g.cellOf(c + Eigen::Vector2d(reach, reach));
  for (int iy = std::max(lo.y(), 0); iy <= std::min(hi.y(), g.dims.y() - 1); ++iy)
    for (int ix = std::max(lo.x(), 0); ix <= std::min(hi.x(), g.dims.x() - 1); ++ix) {
      const Eigen::Vector2d d = g.centerOf(ix, iy) - c;
      if (std::fabs(d.dot(u)) <= length / 2 && std::fabs(d.dot(n)) <= width / 2)
        map(ix, iy) = std::max(map(ix, iy), value);
    }
}

SyntheticScene makeSyntheticScene(const SyntheticSceneSpec& spec) {
  Uniform u(spec.seed);
  SyntheticScene out;
  out.scene.grid = spec.grid;
  const BevGrid& g = spec.grid;
  const double hw = spec.road_half_width;
  // Lanes at y = -5.25, -1.75 (ego's), 1.75, 5.25; the left two drive against the ego (-x).
  const double lanes[4] = {-0.75 * hw, -0.25 * hw, 0.25 * hw, 0.75 * hw};
  for (int k = 0; k < spec.num_agents; ++k) {
    SyntheticAgent a;
    if (k % 5 == 4) {
      // Crossing traffic on the cross street.
      const bool up = u(0, 1) < 0.5;
      a.p0_ego = {spec.cross_street_x + (up ? 3.0 : -3.0), u(-45, 45)};
      a.v_ego = {0.0, (up ? 1.0 : -1.0) * u(3, 10)};
    } else {
      const int lane = int(u(0, 4)) % 4;
      const bool oncoming = lane >= 2;
      double x = u(-45, 48);
      // Keep the ego's own spot free at t = 0.
      if (std::fabs(lanes[lane] - lanes[1]) < 1e-9 && std::fabs(x) < 8.0) x += x < 0 ? -9.0 : 9.0;
      a.p0_ego = {x, lanes[lane] + u(-0.3, 0.3)};
      const double speed = u(0, 1) < 0.2 ? 0.0 : u(2, 12);
      a.v_ego = {(oncoming ? -1.0 : 1.0) * speed, 0.0};
    }
    out.agents.push_back(a);
  }

  // Static layout, the same in every layer: the roads are driveable; buildings line them.
  BevLayer base = BevLayer::empty(g, 0.0);
  for (int iy = 0; iy < g.dims.y(); ++iy)
    for (int ix = 0; ix < g.dims.x(); ++ix) {
      const Eigen::Vector2d q = g.centerOf(ix, iy);
      const bool road = std::fabs(q.y()) < hw || std::fabs(q.x() - spec.cross_street_x) < 6.0;
      const bool sidewalk =
          !road && (std::fabs(q.y()) < hw + 3.0 || std::fabs(q.x() - spec.cross_street_x) < 9.0);
      base.driveable_prob(ix, iy) = road ? float(u(0.85, 1.0)) : float(u(0.0, 0.1));
      if (!road && !sidewalk) base.occupied_prob(ix, iy) = float(u(0.6, 1.0));  // buildings, vegetation
    }

  for (int j = 1; j <= spec.num_layers; ++j) {
    BevLayer l = base;
    l.t = j * spec.dt;
    for (const SyntheticAgent& a : out.agents) {
      const Eigen::Vector2d c = a.p0_ego + l.t * a.v_ego;
      // Forecast uncertainty grows with the horizon: a faint halo around the sure core.
      const double halo = 0.5 + 0.25 * j;
      paintRectangle(l.movable_prob, g, c, a.heading(), a.length + 2 * halo, a.width + halo,
                     float(spec.noise_probability));
      paintRectangle(l.movable_prob, g, c, a.heading(), a.length, a.width, float(u(0.8, 1.0)));
      paintRectangle(l.occupied_prob, g, c, a.heading(), a.length, a.width, 0.9f);
    }
    out.scene.layers.push_back(std::move(l));
  }
  return out;
}

}  // namespace occ4d::planner
