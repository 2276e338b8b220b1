#include "occ4d/metrics/planning.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occ4d::metrics {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

BevOccupancy BevOccupancy::empty(const Eigen::Vector2d& origin, const Eigen::Vector2d& resolution, int nx,
                                 int ny) {
  BevOccupancy b;
  b.origin = origin;
  b.resolution = resolution;
  b.nx = nx;
  b.ny = ny;
  b.occupied.assign(size_t(nx) * size_t(ny), 0);
  return b;
}

BevOccupancy bevFromVoxels(const GridSpec& grid, const std::vector<uint32_t>& indices) {
  BevOccupancy b =
      BevOccupancy::empty(grid.origin.head<2>().cast<double>(), grid.voxel_size.head<2>().cast<double>(),
                          grid.dims.x(), grid.dims.y());
  for (uint32_t idx : indices) {
    if (int64_t(idx) >= grid.numVoxels()) continue;
    const Eigen::Vector3i c = grid.cellOfIndex(idx);
    b.set(c.x(), c.y());
  }
  return b;
}

std::vector<double> trajectoryHeadings(const Trajectory& traj) {
  std::vector<double> yaw(traj.size(), 0.0);
  Eigen::Vector2d prev = Eigen::Vector2d::Zero();
  double last = 0.0;
  for (size_t i = 0; i < traj.size(); ++i) {
    const Eigen::Vector2d d = traj[i] - prev;
    if (d.norm() >= 0.01) last = std::atan2(d.y(), d.x());
    yaw[i] = last;
    prev = traj[i];
  }
  return yaw;
}

Eigen::Vector2d footprintCentre(const Eigen::Vector2d& waypoint, double yaw, const EgoFootprint& fp) {
  return waypoint + fp.centre_ahead * Eigen::Vector2d(std::cos(yaw), std::sin(yaw));
}

bool footprintCollides(const BevOccupancy& bev, const Eigen::Vector2d& waypoint, double yaw,
                       const EgoFootprint& fp) {
  const Eigen::Vector2d centre = footprintCentre(waypoint, yaw, fp);
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double hl = 0.5 * fp.length, hw = 0.5 * fp.width;
  // Bounding box of the rotated rectangle, then a cell-centre-inside test.
  const double ex = std::abs(c) * hl + std::abs(s) * hw;
  const double ey = std::abs(s) * hl + std::abs(c) * hw;
  const int x0 = std::max(0, int(std::floor((centre.x() - ex - bev.origin.x()) / bev.resolution.x())));
  const int x1 =
      std::min(bev.nx - 1, int(std::floor((centre.x() + ex - bev.origin.x()) / bev.resolution.x())));
  const int y0 = std::max(0, int(std::floor((centre.y() - ey - bev.origin.y()) / bev.resolution.y())));
  const int y1 =
      std::min(bev.ny - 1, int(std::floor((centre.y() + ey - bev.origin.y()) / bev.resolution.y())));
  for (int ix = x0; ix <= x1; ++ix)
    for (int iy = y0; iy <= y1; ++iy) {
      if (!bev.at(ix, iy)) continue;
      const Eigen::Vector2d p =
          bev.origin + Eigen::Vector2d((ix + 0.5) * bev.resolution.x(), (iy + 0.5) * bev.resolution.y());
      const Eigen::Vector2d d = p - centre;
      const double lon = c * d.x() + s * d.y();
      const double lat = -s * d.x() + c * d.y();
      if (std::abs(lon) <= hl && std::abs(lat) <= hw) return true;
    }
  return false;
}

std::vector<double> l2PerStep(const Trajectory& pred, const Trajectory& gt) {
  std::vector<double> e;
  for (size_t i = 0; i < std::min(pred.size(), gt.size()); ++i) e.push_back((pred[i] - gt[i]).norm());
  return e;
}

StepCollisions collisionsPerStep(const Trajectory& pred, const Trajectory& gt,
                                 const std::vector<BevOccupancy>& bev, const EgoFootprint& fp) {
  const size_t n = std::min({pred.size(), gt.size(), bev.size()});
  StepCollisions r;
  r.collided.assign(n, 0);
  r.excluded.assign(n, 0);
  const std::vector<double> yaw_pred = trajectoryHeadings(pred), yaw_gt = trajectoryHeadings(gt);
  for (size_t i = 0; i < n; ++i) {
    if (footprintCollides(bev[i], gt[i], yaw_gt[i], fp)) {
      r.excluded[i] = 1;
      continue;
    }
    r.collided[i] = footprintCollides(bev[i], pred[i], yaw_pred[i], fp) ? 1 : 0;
  }
  return r;
}

double HorizonValues::average() const {
  double s = 0.0;
  int n = 0;
  for (double v : {at1, at2, at3})
    if (!std::isnan(v)) {
      s += v;
      ++n;
    }
  return n ? s / n : kNaN;
}

Status PlanningAccumulator::add(const Trajectory& pred, const Trajectory& gt,
                                const std::vector<BevOccupancy>& bev) {
  auto fail = [](std::string m) { return Status::error(std::move(m)); };
  if (pred.size() != gt.size() || bev.size() != gt.size())
    return fail(
        "planned trajectory, ground-truth trajectory and occupancy need one entry per future step (got " +
        std::to_string(pred.size()) + ", " + std::to_string(gt.size()) + ", " + std::to_string(bev.size()) +
        ")");
  if (gt.empty()) return fail("a trajectory needs at least one future step");
  if (samples_ == 0) {
    steps_ = gt.size();
    l2_sum_.assign(steps_, 0.0);
    coll_sum_.assign(steps_, 0.0);
    cumulative_sum_.assign(steps_, 0.0);
  } else if (gt.size() != steps_) {
    return fail("every sample must have " + std::to_string(steps_) + " future steps");
  }
  for (const auto& p : pred)
    if (!p.allFinite()) return fail("planned trajectory has a non-finite waypoint");
  const std::vector<double> l2 = l2PerStep(pred, gt);
  const StepCollisions c = collisionsPerStep(pred, gt, bev, fp_);
  bool any = false;
  for (size_t i = 0; i < steps_; ++i) {
    l2_sum_[i] += l2[i];
    coll_sum_[i] += c.collided[i];
    excluded_ += c.excluded[i];
    any = any || c.collided[i];
    cumulative_sum_[i] += any ? 1.0 : 0.0;
  }
  ++samples_;
  return Status::success();
}

PlanningScores PlanningAccumulator::scores() const {
  PlanningScores s;
  s.samples = samples_;
  s.excluded_steps = excluded_;
  if (samples_ == 0) {
    for (HorizonValues* h :
         {&s.l2_noavg, &s.l2_temavg, &s.collision_noavg, &s.collision_temavg, &s.collision_cumulative})
      *h = {kNaN, kNaN, kNaN};
    return s;
  }
  std::vector<double> cum(steps_);
  for (size_t i = 0; i < steps_; ++i) {
    s.l2_per_step.push_back(l2_sum_[i] / samples_);
    s.collision_per_step.push_back(coll_sum_[i] / samples_);
    cum[i] = cumulative_sum_[i] / samples_;
  }
  // Step index of time T: waypoint k (1-based) is at k * dt.
  auto stepOf = [&](double seconds) { return int(std::lround(seconds / dt_)); };
  auto noavg = [&](const std::vector<double>& v, double T) {
    const int k = stepOf(T);
    return (k >= 1 && size_t(k) <= v.size()) ? v[size_t(k - 1)] : kNaN;
  };
  auto temavg = [&](const std::vector<double>& v, double T) {
    const int k = stepOf(T);
    if (k < 1 || size_t(k) > v.size()) return kNaN;
    double sum = 0.0;
    for (int i = 0; i < k; ++i) sum += v[size_t(i)];
    return sum / k;
  };
  auto fill = [&](HorizonValues& h, const std::vector<double>& v, bool avg) {
    h.at1 = avg ? temavg(v, 1.0) : noavg(v, 1.0);
    h.at2 = avg ? temavg(v, 2.0) : noavg(v, 2.0);
    h.at3 = avg ? temavg(v, 3.0) : noavg(v, 3.0);
  };
  fill(s.l2_noavg, s.l2_per_step, false);
  fill(s.l2_temavg, s.l2_per_step, true);
  fill(s.collision_noavg, s.collision_per_step, false);
  fill(s.collision_temavg, s.collision_per_step, true);
  fill(s.collision_cumulative, cum, false);
  return s;
}

}  // namespace occ4d::metrics
