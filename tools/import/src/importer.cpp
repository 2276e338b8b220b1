#include "occ4d/import/importer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

#include "occ4d/import/raycast.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::import {

namespace {

bool insideBox(const InputBox& b, const Eigen::Vector3f& local, float eps = 0.0f) {
  return std::abs(local.x()) <= 0.5f * b.w + eps && std::abs(local.y()) <= 0.5f * b.l + eps &&
         local.z() >= -eps && local.z() <= b.h + eps;
}

/// LiDAR-frame point -> box frame (x along w, y along l, z up from the bottom centre).
Eigen::Vector3f toBoxLocal(const InputBox& b, const Eigen::Vector3f& p) {
  const Eigen::Vector3f d = p - b.bottom_centre;
  const float c = std::cos(b.yaw), s = std::sin(b.yaw);
  return {c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z()};
}

/// The cell holding p (grid frame), checked in double first: real inputs may hold points far
/// outside any grid, and a float beyond int's range must never reach GridSpec::cellOf.
std::optional<uint32_t> cellIndex(const GridSpec& g, const Eigen::Vector3d& p) {
  const Eigen::Vector3d lo = g.origin.cast<double>(), hi = g.maxCorner().cast<double>();
  for (int k = 0; k < 3; ++k)
    if (!(p[k] >= lo[k] && p[k] < hi[k])) return std::nullopt;  // also NaN
  return g.indexOf(p.cast<float>());
}

/// Majority class of a run of (index, class) pairs; ties go to the lower class id.
uint8_t majority(const std::array<uint32_t, kNumClasses>& counts) {
  int best = 0;
  for (int c = 1; c < kNumClasses; ++c)
    if (counts[size_t(c)] > counts[size_t(best)]) best = c;
  return uint8_t(best);
}

}  // namespace

Status ImportParams::isValid() const {
  std::string why;
  if (const Status st = grid.isValid(); !st.ok()) why += st.message + "; ";
  if (history < 0 || history > 20) why += "history must be in 0..20; ";
  if (future < 1 || future > 20) why += "future must be in 1..20; ";
  if (sensor_height && !(*sensor_height > 0.0 && *sensor_height <= 10.0))
    why += "sensor height must be in (0, 10] m; ";
  if (why.empty()) return Status::success();
  return Status::error(why.substr(0, why.size() - 2));
}

Eigen::Isometry3d gravityAligned(const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d R = T.linear();
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  out.translation() = T.translation();
  return out;
}

Importer::Importer(const InputSequence& input, const ImportParams& params) : in_(input), p_(params) {
  const GridSpec& g = p_.grid;
  const size_t n = in_.frames.size();
  summary_.frames = n;
  summary_.windows = size_t(windowCount());
  for (int w = 0; w < windowCount(); ++w) summary_.present_frames.push_back(size_t(p_.history + w));
  for (size_t k = 0; k < n; ++k) {
    const InputFrame& f = in_.frames[k];
    const Eigen::Isometry3d T_we = p_.gravity_aligned ? gravityAligned(f.T_world_ego) : f.T_world_ego;
    // The grid frame: ego axes (x forward, y left, z up) with its origin at the LiDAR, as the
    // simulator's "ego (LiDAR) frame" (the road is the layer at z ~ -1.84 m); with
    // sensor_height, that far above the ego origin (the road) instead of at the LiDAR's height.
    Eigen::Isometry3d T_eg = Eigen::Isometry3d::Identity();
    T_eg.translation() = f.T_ego_lidar.translation();
    if (p_.sensor_height) T_eg.translation().z() = *p_.sensor_height;
    T_world_ego_.push_back(T_we);
    T_world_grid_.push_back(T_we * T_eg);
    T_world_lidar_.push_back(T_we * f.T_ego_lidar);
    if (k > 0) {
      const double dt = double(f.timestamp_us - in_.frames[k - 1].timestamp_us) * 1e-6;
      summary_.min_dt = k == 1 ? dt : std::min(summary_.min_dt, dt);
      summary_.max_dt = k == 1 ? dt : std::max(summary_.max_dt, dt);
    }
  }
  // Instances: the movable boxes' tracks.
  std::map<int32_t, Instance> inst;
  for (size_t k = 0; k < n; ++k)
    for (const InputBox& b : in_.frames[k].boxes) {
      ++summary_.boxes;
      if (!isMovableClass(b.cls)) {
        ++summary_.static_class_boxes;
        continue;
      }
      Instance& i = inst[b.instance];
      i.id = b.instance;
      i.cls = b.cls;
      // Entirely outside its own frame's grid (box corners' bounding box misses the grid).
      const Eigen::Isometry3d T_gb = T_world_grid_[k].inverse() * T_world_lidar_[k] *
                                     Eigen::Translation3d(b.bottom_centre.cast<double>()) *
                                     Eigen::AngleAxisd(b.yaw, Eigen::Vector3d::UnitZ());
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d q =
            T_gb * Eigen::Vector3d((c & 1 ? 0.5 : -0.5) * b.w, (c & 2 ? 0.5 : -0.5) * b.l, c & 4 ? b.h : 0.0);
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
      const Eigen::Vector3d glo = g.origin.cast<double>(), ghi = g.maxCorner().cast<double>();
      if ((hi.array() < glo.array()).any() || (lo.array() >= ghi.array()).any())
        ++summary_.boxes_outside_grid;
    }
  // Points: noise dropped; movable points in a movable box go to their instance (box frame),
  // static points to the world-frame static scene.
  frame_points_.resize(n);
  for (size_t k = 0; k < n; ++k) {
    const InputFrame& f = in_.frames[k];
    const Eigen::Isometry3d T_gl = T_world_grid_[k].inverse() * T_world_lidar_[k];
    std::vector<FramePoint>& out = frame_points_[k];
    out.reserve(f.points.size());
    // Movable boxes of this frame by instance id, so a point in two boxes goes to the lower id.
    std::vector<size_t> order;
    for (size_t b = 0; b < f.boxes.size(); ++b)
      if (isMovableClass(f.boxes[b].cls)) order.push_back(b);
    std::sort(order.begin(), order.end(),
              [&](size_t a, size_t b) { return f.boxes[a].instance < f.boxes[b].instance; });
    for (size_t i = 0; i < f.points.size(); ++i) {
      ++summary_.points;
      const uint8_t cls = f.labels[i];
      if (cls == 0) {
        ++summary_.noise_points;
        continue;
      }
      const Eigen::Vector3f& p = f.points[i];
      if (!cellIndex(g, T_gl * p.cast<double>())) ++summary_.points_outside_grid;
      FramePoint fp{p, cls, -1};
      Eigen::Vector3f local;
      for (size_t b : order) {
        local = toBoxLocal(f.boxes[b], p);
        if (insideBox(f.boxes[b], local)) {
          fp.box = int(b);
          break;
        }
      }
      if (isMovableClass(cls)) {
        if (fp.box >= 0) {
          inst[f.boxes[size_t(fp.box)].instance].local_points.push_back(local);
          ++summary_.object_points;
        } else {
          ++summary_.movable_points_outside_boxes;
        }
      } else {
        if (fp.box >= 0) ++summary_.static_points_in_boxes;
        static_world_.push_back(T_world_lidar_[k] * p.cast<double>());
        static_cls_.push_back(cls);
      }
      out.push_back(fp);
    }
  }
  for (auto& [id, i] : inst) {
    if (i.local_points.empty()) ++summary_.instances_without_points;
    instances_.push_back(std::move(i));
  }
  summary_.instances = instances_.size();
}

int Importer::windowCount() const {
  const int n = int(in_.frames.size()) - p_.history - p_.future;
  return std::max(0, n);
}

Eigen::Isometry3d Importer::T_world_box(size_t k, size_t b) const {
  const InputBox& x = in_.frames[k].boxes[b];
  return T_world_lidar_[k] * Eigen::Translation3d(x.bottom_centre.cast<double>()) *
         Eigen::AngleAxisd(double(x.yaw), Eigen::Vector3d::UnitZ());
}

Eigen::Vector3d Importer::boxCentreWorld(size_t k, size_t b) const {
  return T_world_box(k, b) * Eigen::Vector3d(0, 0, 0.5 * in_.frames[k].boxes[b].h);
}

int Importer::boxOfInstance(size_t k, int32_t id) const {
  const auto& boxes = in_.frames[k].boxes;
  for (size_t b = 0; b < boxes.size(); ++b)
    if (boxes[b].instance == id) return int(b);
  return -1;
}

Eigen::Vector3d Importer::previousCentreWorld(size_t k, size_t b) const {
  if (k > 0) {
    const int pb = boxOfInstance(k - 1, in_.frames[k].boxes[b].instance);
    if (pb >= 0) return boxCentreWorld(k - 1, size_t(pb));
  }
  return boxCentreWorld(k, b);
}

std::vector<uint8_t> Importer::staticLabels(size_t ref) const {
  const GridSpec& g = p_.grid;
  const Eigen::Isometry3d T_rw = T_world_grid_[ref].inverse();
  std::vector<std::pair<uint32_t, uint8_t>> hits;
  hits.reserve(static_world_.size());
  for (size_t i = 0; i < static_world_.size(); ++i)
    if (auto idx = cellIndex(g, T_rw * static_world_[i])) hits.push_back({*idx, static_cls_[i]});
  std::sort(hits.begin(), hits.end());
  std::vector<uint8_t> labels(size_t(g.numVoxels()), 0);
  for (size_t i = 0; i < hits.size();) {
    std::array<uint32_t, kNumClasses> counts{};
    size_t j = i;
    for (; j < hits.size() && hits[j].first == hits[i].first; ++j) ++counts[hits[j].second];
    labels[hits[i].first] = majority(counts);
    i = j;
  }
  return labels;
}

sim::FrameData Importer::groundTruth(size_t k, size_t ref, const std::vector<uint8_t>& static_labels) const {
  const GridSpec& g = p_.grid;
  sim::FrameData f;
  std::vector<uint8_t> labels = static_labels;
  const Eigen::Isometry3d T_rw = T_world_grid_[ref].inverse();
  const InputFrame& fr = in_.frames[k];
  // Fine voxels per box, written after all boxes, higher ids first so the lower id keeps a voxel.
  std::vector<std::pair<int32_t, std::pair<uint8_t, std::vector<uint32_t>>>> fine;
  for (size_t b = 0; b < fr.boxes.size(); ++b) {
    const InputBox& box = fr.boxes[b];
    if (!isMovableClass(box.cls)) continue;
    const Eigen::Isometry3d T_rb = T_rw * T_world_box(k, b);
    const Eigen::Isometry3d T_br = T_rb.inverse();
    const Eigen::Vector3f centre = (T_rb * Eigen::Vector3d(0, 0, 0.5 * box.h)).cast<float>();
    const Eigen::Vector3f prev = (T_rw * previousCentreWorld(k, b)).cast<float>();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d q = T_rb * Eigen::Vector3d((c & 1 ? 0.5 : -0.5) * box.w,
                                                       (c & 2 ? 0.5 : -0.5) * box.l, c & 4 ? box.h : 0.0);
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
    // The cells the box's bounding box covers, clamped to the grid in double (a huge box must not
    // overflow a cell index).
    const Eigen::Vector3d glo = g.origin.cast<double>(), ghi = g.maxCorner().cast<double>();
    if ((hi.array() < glo.array()).any() || (lo.array() >= ghi.array()).any()) continue;
    const Eigen::Vector3i a = g.cellOf(lo.cwiseMax(glo).cast<float>()).cwiseMax(Eigen::Vector3i::Zero());
    const Eigen::Vector3i e =
        g.cellOf(hi.cwiseMin(ghi).cast<float>()).cwiseMin(g.dims - Eigen::Vector3i::Ones());
    std::vector<uint32_t> cells;
    for (int ix = a.x(); ix <= e.x(); ++ix)
      for (int iy = a.y(); iy <= e.y(); ++iy)
        for (int iz = a.z(); iz <= e.z(); ++iz) {
          const Eigen::Vector3i c(ix, iy, iz);
          const Eigen::Vector3f local = (T_br * g.centerOfCell(c).cast<double>()).cast<float>();
          if (insideBox(box, local)) cells.push_back(g.linearIndex(c));
        }
    // Smaller than a voxel (a pedestrian on the coarse grid): the voxel holding its centre.
    if (cells.empty())
      if (auto idx = cellIndex(g, centre.cast<double>())) cells.push_back(*idx);
    for (uint32_t idx : cells)
      f.movable.push_back({idx, box.cls, uint32_t(box.instance), prev - g.centerOfIndex(idx)});
    // Fine-grained: the instance's aggregated points, placed by this box.
    const auto it = std::lower_bound(instances_.begin(), instances_.end(), box.instance,
                                     [](const Instance& i, int32_t id) { return i.id < id; });
    if (it == instances_.end() || it->id != box.instance) continue;
    std::vector<uint32_t> pts;
    for (const Eigen::Vector3f& lp : it->local_points) {
      if (!insideBox(box, lp, 1e-4f)) continue;  // aggregated from a box of another size
      if (auto idx = cellIndex(g, T_rb * lp.cast<double>())) pts.push_back(*idx);
    }
    std::sort(pts.begin(), pts.end());
    pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
    fine.push_back({box.instance, {box.cls, std::move(pts)}});
  }
  std::sort(fine.begin(), fine.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
  for (const auto& [id, cv] : fine)
    for (uint32_t idx : cv.second) labels[idx] = cv.first;
  // One movable label per voxel: where boxes overlap, the lower instance id keeps it (as occ4d-sim).
  std::sort(f.movable.begin(), f.movable.end(), [](const sim::MovableLabel& x, const sim::MovableLabel& y) {
    return x.index != y.index ? x.index < y.index : x.instance < y.instance;
  });
  f.movable.erase(
      std::unique(f.movable.begin(), f.movable.end(),
                  [](const sim::MovableLabel& x, const sim::MovableLabel& y) { return x.index == y.index; }),
      f.movable.end());
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i]) f.semantics.push_back({uint32_t(i), labels[i]});
  f.T_world_ego = T_world_grid_[k];
  f.timestamp_us = fr.timestamp_us;
  f.stamp = double(fr.timestamp_us - in_.frames[ref].timestamp_us) * 1e-6;
  f.t = int(k) - int(ref);
  return f;
}

Importer::Observation Importer::observe(size_t k, size_t ref) const {
  const GridSpec& g = p_.grid;
  Observation o;
  const Eigen::Isometry3d T_rl = T_world_grid_[ref].inverse() * T_world_lidar_[k];
  const Eigen::Vector3d sensor = T_rl.translation();
  std::vector<uint8_t> seen(size_t(g.numVoxels()), 0);
  struct Hit {
    uint32_t index;
    uint8_t cls;
    int box;
  };
  std::vector<Hit> hits;
  hits.reserve(frame_points_[k].size());
  for (const FramePoint& fp : frame_points_[k]) {
    const Eigen::Vector3d q = T_rl * fp.lidar.cast<double>();
    castRay(g, sensor, q, seen);
    if (auto idx = cellIndex(g, q)) hits.push_back({*idx, fp.cls, fp.box});
  }
  std::sort(hits.begin(), hits.end(), [](const Hit& a, const Hit& b) { return a.index < b.index; });
  const Eigen::Isometry3d T_rw = T_world_grid_[ref].inverse();
  for (size_t i = 0; i < hits.size();) {
    std::array<uint32_t, kNumClasses> counts{};
    size_t j = i;
    for (; j < hits.size() && hits[j].index == hits[i].index; ++j) ++counts[hits[j].cls];
    sim::ObservedVoxel v;
    v.index = hits[i].index;
    v.cls = majority(counts);
    v.probability = 1.0f;
    if (isMovableClass(v.cls)) {
      // Flow from the box its points of that class are in (the lowest box index among them).
      int box = -1;
      for (size_t m = i; m < j; ++m)
        if (hits[m].cls == v.cls && hits[m].box >= 0 && (box < 0 || hits[m].box < box)) box = hits[m].box;
      if (box >= 0)
        v.flow = (T_rw * previousCentreWorld(k, size_t(box))).cast<float>() - g.centerOfIndex(v.index);
    }
    seen[v.index] = 1;  // listed voxels are observed whatever the rays did
    o.voxels.push_back(v);
    i = j;
  }
  for (uint8_t s : seen) o.observed_cells += s;
  o.observed_mask = packMask(seen);
  return o;
}

sim::SequenceData Importer::window(int w) const {
  const size_t ref = size_t(p_.history + w);
  sim::SequenceData s;
  char name[32];
  std::snprintf(name, sizeof(name), "seq_%05d", w);
  s.name = name;
  s.index = uint64_t(w);
  s.layout = "real";
  s.grid = p_.grid;
  s.history = p_.history;
  s.future = p_.future;
  s.T_world_present = T_world_grid_[ref];
  const size_t k_first = ref - size_t(p_.history), k_last = ref + size_t(p_.future);
  // The nominal step: the mean keyframe spacing of the whole input to the millisecond, so every
  // window of a set shares it (the evaluators require one dt per set); each frame's stamp holds
  // its recorded time.
  const double mean_us = double(in_.frames.back().timestamp_us - in_.frames.front().timestamp_us) /
                         double(in_.frames.size() - 1);
  s.dt = std::max(1e-3, std::round(mean_us * 1e-3) * 1e-3);
  const std::vector<uint8_t> static_labels = staticLabels(ref);
  for (size_t k = k_first; k <= k_last; ++k) {
    s.frames.push_back(groundTruth(k, ref, static_labels));
    if (k <= ref || p_.observe_all) {
      Observation ob = observe(k, ref);
      sim::ObservedData od;
      od.t = int(k) - int(ref);
      od.voxels = std::move(ob.voxels);
      od.observed_mask = std::move(ob.observed_mask);
      s.observed.push_back(std::move(od));
    }
  }
  const Eigen::Isometry3d T_pw = s.T_world_present.inverse();
  for (size_t k = ref + 1; k <= k_last; ++k) {
    const Eigen::Isometry3d T_prev_now = T_world_grid_[k - 1].inverse() * T_world_grid_[k];
    const double dt = double(in_.frames[k].timestamp_us - in_.frames[k - 1].timestamp_us) * 1e-6;
    sim::EgoAction a;
    a.delta = T_prev_now.translation().head<2>();
    a.velocity = a.delta / dt;
    const double dyaw = std::atan2(T_prev_now.linear()(1, 0), T_prev_now.linear()(0, 0));
    a.curvature = a.delta.norm() > 1e-3 ? dyaw / a.delta.norm() : 0.0;
    s.actions.push_back(a);
    const Eigen::Isometry3d T_pn = T_pw * T_world_grid_[k];
    s.ego_trajectory.push_back(T_pn.translation().head<2>());
    s.ego_yaw.push_back(std::atan2(T_pn.linear()(1, 0), T_pn.linear()(0, 0)));
  }
  s.command = sim::commandFromTrajectory(s.ego_trajectory);
  return s;
}

}  // namespace occ4d::import
