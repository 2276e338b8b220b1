#include "demo_scene.hpp"

#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>

#include "occ4d/model/classes.hpp"

namespace occ4d::render::demo {

namespace {
constexpr double kRes = 0.2;
constexpr double kDt = 0.5;        // layer spacing (docs/DESIGN.md Δ)
constexpr double kEgoSpeed = 6.0;  // m/s along +x in the right lane
}  // namespace

LayerCloud streetLayer(int step) {
  LayerCloud c;
  c.resolution = kRes;
  c.frame = "world";
  std::mt19937 rng(unsigned(11 + step));
  // Later layers are less certain: the forecast spreads (docs/DESIGN.md: w_j falls with j).
  std::uniform_real_distribution<float> p_static(0.75f, 1.0f), p_moving(0.9f - 0.08f * step, 1.0f);
  const float t = float(kDt * step);
  auto at = [&](int i) { return float((i + 0.5) * kRes); };
  auto add = [&](int ix, int iy, int iz, int label, float p, float fx = 0, float fy = 0) {
    c.points.push_back({at(ix), at(iy), at(iz), uint8_t(label), p, fx, fy, 0.f, t});
  };
  const int ground = -9;
  for (int ix = -150; ix < 250; ++ix)
    for (int iy = -50; iy < 50; ++iy) {
      const int a = std::abs(2 * iy + 1);
      add(ix, iy, ground, a < 40 ? 11 : a < 64 ? 13 : 14, p_static(rng));
    }
  // Lane marking gaps are left out on purpose: BEV shows classes, not paint.
  for (int ix = -140; ix < 40; ++ix)
    for (int iy = 40; iy < 43; ++iy)
      for (int iz = ground + 1; iz < 8; ++iz) add(ix, iy, iz, 15, p_static(rng));
  for (int ix = 90; ix < 240; ++ix)
    for (int iy = 44; iy < 47; ++iy)
      for (int iz = ground + 1; iz < 10; ++iz) add(ix, iy, iz, 15, p_static(rng));
  auto tree = [&](int cx, int cy) {
    for (int ix = -8; ix <= 8; ++ix)
      for (int iy = -8; iy <= 8; ++iy)
        for (int iz = -1; iz < 5; ++iz)
          if (ix * ix + iy * iy <= 64) add(cx + ix, cy + iy, iz, 16, p_static(rng));
  };
  for (int k = 0; k < 4; ++k) tree(-100 + 90 * k, -42);
  for (int k = 0; k < 5; ++k)
    for (int iz = ground + 1; iz < ground + 4; ++iz) add(150 + 10 * k, -18, iz, 8, p_static(rng));
  // Movers: position at this step = start - step · flow (flow is backward, per layer).
  auto mover = [&](double x0, double y0, float fx, float fy, int label, int len, int wid, int hgt) {
    const int bx = int(std::lround((x0 - step * fx) / kRes)), by = int(std::lround((y0 - step * fy) / kRes));
    for (int ix = 0; ix < len; ++ix)
      for (int iy = 0; iy < wid; ++iy)
        for (int iz = 0; iz < hgt; ++iz) add(bx + ix, by + iy, ground + 1 + iz, label, p_moving(rng), fx, fy);
  };
  mover(22.0, -3.0, -2.5f, 0.f, 4, 22, 9, 7);   // car ahead in our lane, 5 m/s
  mover(30.0, 0.6, 4.0f, 0.f, 10, 40, 12, 14);  // oncoming truck, 8 m/s
  mover(-20.0, 0.8, 3.5f, 0.f, 4, 22, 9, 7);    // oncoming car passing behind
  mover(20.0, 6.5, 0.f, 0.6f, 7, 3, 3, 9);      // pedestrian stepping towards the road
  mover(-8.0, -5.2, -2.0f, 0.f, 2, 9, 3, 7);    // cyclist on the right edge
  return c;
}

void addPlanning(const LayerCloud& layer, int step, RenderOptions& o) {
  o.ego_xy = {kEgoSpeed * kDt * step, -2.0};
  o.ego_yaw = 0.0;
  // A stand-in for model/planner's cost map so the overlay can be seen: obstacle occupancy
  // blurred into a safety margin (the real one comes from the planner).
  CostMap cm;
  cm.cell_m = 0.5;
  cm.origin = {o.ego_xy.x() - 40.0, o.ego_xy.y() - 40.0};
  cv::Mat occ(160, 160, CV_32F, cv::Scalar(0));
  for (const auto& p : layer.points) {
    // Obstacles only: the ground layer (road, sidewalk, terrain) and anything above 1 m are free
    // to drive under or over for this picture.
    if (p.probability < 0.5f || p.label == 0 || p.z < -1.6f || p.z > 1.0f) continue;
    const int r = int(std::floor((p.x - cm.origin.x()) / cm.cell_m));
    const int cc = int(std::floor((p.y - cm.origin.y()) / cm.cell_m));
    if (r >= 0 && cc >= 0 && r < occ.rows && cc < occ.cols)
      occ.at<float>(r, cc) = std::max(occ.at<float>(r, cc), p.probability);
  }
  cv::GaussianBlur(occ, cm.cost, cv::Size(0, 0), 2.0);
  // Only show cost where it matters, so the occupancy colours stay readable elsewhere.
  for (int r = 0; r < cm.cost.rows; ++r)
    for (int cc = 0; cc < cm.cost.cols; ++cc)
      if (cm.cost.at<float>(r, cc) < 0.02f)
        cm.cost.at<float>(r, cc) = std::numeric_limits<float>::quiet_NaN();
  cm.min_cost = 0.0;
  cm.max_cost = 0.6;
  // Candidates: constant-curvature arcs at two speeds over 3 s (6 waypoints at Δ = 0.5 s), as
  // the sampler's circles (docs/DESIGN.md planner) would give; the lowest summed cost wins.
  o.trajectories.clear();
  double best = std::numeric_limits<double>::infinity();
  for (double v : {4.0, 7.0})
    for (double kappa : {-0.06, -0.03, -0.012, 0.0, 0.012, 0.03, 0.06}) {
      std::vector<Eigen::Vector2d> wps;
      double cost = 0;
      for (int j = 1; j <= 6; ++j) {
        const double s = v * kDt * j;
        const double dx = std::abs(kappa) < 1e-9 ? s : std::sin(kappa * s) / kappa;
        const double dy = std::abs(kappa) < 1e-9 ? 0.0 : (1.0 - std::cos(kappa * s)) / kappa;
        const Eigen::Vector2d w = o.ego_xy + Eigen::Vector2d(dx, dy);
        wps.push_back(w);
        const int r = int(std::floor((w.x() - cm.origin.x()) / cm.cell_m));
        const int cc = int(std::floor((w.y() - cm.origin.y()) / cm.cell_m));
        if (r >= 0 && cc >= 0 && r < cm.cost.rows && cc < cm.cost.cols &&
            std::isfinite(cm.cost.at<float>(r, cc)))
          cost += 30.0 * cm.cost.at<float>(r, cc);
        cost += 3.0 * std::max(0.0, w.y() + 0.3);        // keep right: the left lane is oncoming traffic
        if (std::abs(w.y()) > 4.0 - 0.925) cost += 5.0;  // road safety (weight 5): footprint off the road
      }
      cost += 0.5 * (7.0 - v) + 2.0 * std::abs(kappa) * 10.0;  // progress and comfort terms
      if (cost < best) best = cost, o.chosen = int(o.trajectories.size());
      o.trajectories.push_back(std::move(wps));
    }
  o.cost_map = cm;
}

}  // namespace occ4d::render::demo
