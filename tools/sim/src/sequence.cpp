#include "occ4d/sim/sequence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "occ4d/model/classes.hpp"

namespace occ4d::sim {

Status SequenceParams::isValid() const {
  std::string why;
  if (const Status st = grid.isValid(); !st.ok()) why += st.message + "; ";
  if (!(dt > 0.0 && dt <= 5.0)) why += "dt must be in (0, 5] s; ";
  if (history < 0 || history > 20) why += "history must be in 0..20; ";
  if (future < 1 || future > 20) why += "future must be in 1..20; ";
  if (!(warmup >= 0.0)) why += "warmup must be >= 0; ";
  if (const Status st = scene.isValid(); !st.ok()) why += st.message + "; ";
  if (const Status st = observation.isValid(); !st.ok()) why += st.message + "; ";
  if (why.empty()) return Status::success();
  return Status::error(why.substr(0, why.size() - 2));
}

const FrameData* SequenceData::frameAt(int t) const {
  for (const FrameData& f : frames)
    if (f.t == t) return &f;
  return nullptr;
}

Command commandFromTrajectory(const std::vector<Eigen::Vector2d>& trajectory, double threshold) {
  if (trajectory.empty()) return Command::kForward;
  const double y = trajectory.back().y();
  if (y > threshold) return Command::kLeft;
  if (y < -threshold) return Command::kRight;
  return Command::kForward;
}

namespace {

/// A box in the grid's frame: centre (x, y), yaw, size (l, w, h), bottom z0.
struct RefBox {
  Eigen::Vector2f centre;
  float yaw;
  Eigen::Vector3f size;
  float z0;
};

RefBox toRef(const GroundBox& b, const Eigen::Isometry3d& T_ref_world, double ground_z_world) {
  const Eigen::Vector3d c = T_ref_world * Eigen::Vector3d(b.centre.x(), b.centre.y(), ground_z_world + b.z0);
  const Eigen::Matrix3d R = T_ref_world.linear();
  const double yaw_ref = std::atan2(R(1, 0), R(0, 0));
  return {c.head<2>().cast<float>(), float(b.yaw + yaw_ref), b.size.cast<float>(), float(c.z())};
}

/// Calls f(linear index, local point (x along yaw, y, z above bottom)) for every cell whose centre
/// is inside the box.
template <typename F>
void forCellsInBox(const GridSpec& g, const RefBox& b, F&& f) {
  const float c = std::cos(b.yaw), s = std::sin(b.yaw);
  const float hl = 0.5f * b.size.x(), hw = 0.5f * b.size.y();
  const float ex = std::abs(c) * hl + std::abs(s) * hw, ey = std::abs(s) * hl + std::abs(c) * hw;
  const Eigen::Vector3i lo = g.cellOf({b.centre.x() - ex, b.centre.y() - ey, b.z0});
  const Eigen::Vector3i hi = g.cellOf({b.centre.x() + ex, b.centre.y() + ey, b.z0 + b.size.z()});
  const Eigen::Vector3i a = lo.cwiseMax(Eigen::Vector3i::Zero());
  const Eigen::Vector3i e = hi.cwiseMin(g.dims - Eigen::Vector3i::Ones());
  for (int ix = a.x(); ix <= e.x(); ++ix)
    for (int iy = a.y(); iy <= e.y(); ++iy) {
      const Eigen::Vector3f p = g.centerOfCell({ix, iy, 0});
      const float dx = p.x() - b.centre.x(), dy = p.y() - b.centre.y();
      const float lx = c * dx + s * dy, ly = -s * dx + c * dy;
      if (std::abs(lx) > hl || std::abs(ly) > hw) continue;
      for (int iz = a.z(); iz <= e.z(); ++iz) {
        const float lz = g.centerOfCell({ix, iy, iz}).z() - b.z0;
        if (lz < 0.0f || lz > b.size.z()) continue;
        f(g.linearIndex({ix, iy, iz}), Eigen::Vector3f(lx, ly, lz));
      }
    }
}

bool boxMayTouchGrid(const GridSpec& g, const RefBox& b) {
  const float r = 0.5f * b.size.head<2>().norm();
  const Eigen::Vector3f mx = g.maxCorner();
  return b.centre.x() + r >= g.origin.x() && b.centre.x() - r < mx.x() && b.centre.y() + r >= g.origin.y() &&
         b.centre.y() - r < mx.y() && b.z0 < mx.z() && b.z0 + b.size.z() >= g.origin.z();
}

/// Static world (ground and static objects) as a dense label grid in the frame T_world_ref.
std::vector<uint8_t> rasteriseStatic(const Scene& scene, const Eigen::Isometry3d& T_world_ref,
                                     const GridSpec& g) {
  std::vector<uint8_t> labels(size_t(g.numVoxels()), 0);
  const Eigen::Isometry3d T_ref_world = T_world_ref.inverse();
  const double z_ref_origin = T_world_ref.translation().z();
  for (int ix = 0; ix < g.dims.x(); ++ix)
    for (int iy = 0; iy < g.dims.y(); ++iy) {
      const Eigen::Vector3f c = g.centerOfCell({ix, iy, 0});
      const Eigen::Vector3d w = T_world_ref * Eigen::Vector3d(c.x(), c.y(), 0.0);
      const uint8_t cls = scene.groundClassAt(w.head<2>());
      // The surface voxel: the cell just below the ground surface height.
      const double z_ref = scene.groundHeightAt(w.head<2>()) - z_ref_origin - 0.01;
      const int iz = g.cellOf({c.x(), c.y(), float(z_ref)}).z();
      if (iz >= 0 && iz < g.dims.z()) labels[g.linearIndex({ix, iy, iz})] = cls;
    }
  const float vx = g.voxel_size.head<2>().maxCoeff(), vz = g.voxel_size.z();
  for (const StaticObject& o : scene.statics()) {
    const RefBox b = toRef(o.box, T_ref_world, 0.0);
    if (!boxMayTouchGrid(g, b)) continue;
    const float hl = 0.5f * b.size.x() - vx, hw = 0.5f * b.size.y() - vx, top = b.size.z() - vz;
    bool any = false;
    forCellsInBox(g, b, [&](uint32_t idx, const Eigen::Vector3f& l) {
      any = true;
      // Buildings are shells: walls and roof one voxel thick (what a LiDAR map would hold).
      if (o.shell && std::abs(l.x()) < hl && std::abs(l.y()) < hw && l.z() < top) return;
      labels[idx] = o.cls;
    });
    if (!any) {
      // Smaller than a voxel (cones on the coarse grid): the voxel holding its middle.
      if (auto idx = g.indexOf({b.centre.x(), b.centre.y(), b.z0 + 0.5f * b.size.z()})) labels[*idx] = o.cls;
    }
  }
  return labels;
}

struct AgentPose {
  Eigen::Vector2f centre;  // ref frame
  float yaw;
  float z0;
};

AgentPose agentPoseInRef(const Scene& scene, const AgentState& st, const Eigen::Isometry3d& T_ref_world) {
  GroundBox b{st.position, st.yaw, Eigen::Vector3d::Ones(), 0.0};
  const RefBox r = toRef(b, T_ref_world, scene.groundHeightAt(st.position));
  return {r.centre, r.yaw, r.z0};
}

FrameData rasterise(const Scene& scene, double t, double dt, const Eigen::Isometry3d& T_world_ref,
                    const GridSpec& g, const std::vector<uint8_t>& static_labels) {
  FrameData f;
  std::vector<uint8_t> labels = static_labels;
  const Eigen::Isometry3d T_ref_world = T_world_ref.inverse();
  const bool has_prev = t - dt >= scene.tBegin() - 1e-9;
  for (size_t i = 0; i < scene.agents().size(); ++i) {
    const Agent& a = scene.agents()[i];
    const AgentPose now = agentPoseInRef(scene, scene.agentAt(i, t), T_ref_world);
    const RefBox box{now.centre, now.yaw, a.size.cast<float>(), now.z0};
    if (!boxMayTouchGrid(g, box)) continue;
    const Eigen::Vector3f centre_now(now.centre.x(), now.centre.y(), now.z0 + 0.5f * float(a.size.z()));
    Eigen::Vector3f centre_prev = centre_now;
    if (has_prev) {
      const AgentPose prev = agentPoseInRef(scene, scene.agentAt(i, t - dt), T_ref_world);
      centre_prev = {prev.centre.x(), prev.centre.y(), prev.z0 + 0.5f * float(a.size.z())};
    }
    // Inflated occupancy: the whole bounding box (Cam4DOcc marks voxels inside boxes as GMO).
    std::vector<std::pair<uint32_t, Eigen::Vector3f>> cells;
    forCellsInBox(g, box, [&](uint32_t idx, const Eigen::Vector3f& l) { cells.push_back({idx, l}); });
    if (cells.empty()) {
      if (auto idx = g.indexOf(centre_now))
        cells.push_back({*idx, Eigen::Vector3f(0, 0, 0.5f * float(a.size.z()))});
    }
    for (const auto& [idx, l] : cells) {
      (void)l;
      f.movable.push_back({idx, a.cls, a.id, centre_prev - g.centerOfIndex(idx)});
    }
    // Fine-grained: the surface of the detailed shape, within the same cells.
    std::vector<uint32_t> inside;
    for (const auto& [idx, l] : cells) {
      const Eigen::Vector3d p(double(l.x()), double(l.y()), double(l.z()));
      for (const ShapePart& sp : a.parts)
        if ((p.array() >= sp.min.array()).all() && (p.array() <= sp.max.array()).all()) {
          inside.push_back(idx);
          break;
        }
    }
    std::sort(inside.begin(), inside.end());
    if (inside.empty() && !cells.empty()) inside.push_back(cells.front().first);
    for (uint32_t idx : inside) {
      const Eigen::Vector3i c = g.cellOfIndex(idx);
      bool surface = false;
      for (int k = 0; k < 6 && !surface; ++k) {
        Eigen::Vector3i q = c;
        q[k / 2] += (k % 2) ? 1 : -1;
        if (!g.containsCell(q) || !std::binary_search(inside.begin(), inside.end(), g.linearIndex(q)))
          surface = true;
      }
      if (surface) labels[idx] = a.cls;
    }
  }
  // One label per voxel: where boxes overlap, the lower instance id keeps the voxel.
  std::sort(f.movable.begin(), f.movable.end(), [](const MovableLabel& x, const MovableLabel& y) {
    return x.index != y.index ? x.index < y.index : x.instance < y.instance;
  });
  f.movable.erase(
      std::unique(f.movable.begin(), f.movable.end(),
                  [](const MovableLabel& x, const MovableLabel& y) { return x.index == y.index; }),
      f.movable.end());
  for (size_t i = 0; i < labels.size(); ++i)
    if (labels[i]) f.semantics.push_back({uint32_t(i), labels[i]});
  f.stamp = t;
  return f;
}

}  // namespace

FrameData rasteriseFrame(const Scene& scene, double t, double dt, const Eigen::Isometry3d& T_world_ref,
                         const GridSpec& grid) {
  FrameData f = rasterise(scene, t, dt, T_world_ref, grid, rasteriseStatic(scene, T_world_ref, grid));
  f.T_world_ego = scene.egoPose(t);
  return f;
}

SequenceData generateSequence(const SequenceParams& params, uint64_t seed, uint64_t index) {
  Rng rng(seed, index);
  const double dt = params.dt;
  const int substeps = std::max(1, int(std::ceil(dt / 0.1 - 1e-9)));
  const double t_begin = -params.history * dt - params.warmup;
  const double t_end = params.future * dt;
  const Scene scene = Scene::generate(params.scene, rng, t_begin, t_end, dt / substeps);

  SequenceData seq;
  char name[32];
  std::snprintf(name, sizeof(name), "seq_%05llu", static_cast<unsigned long long>(index));
  seq.name = name;
  seq.seed = seed;
  seq.index = index;
  seq.layout = layoutName(scene.layout());
  seq.grid = params.grid;
  seq.dt = dt;
  seq.history = params.history;
  seq.future = params.future;
  seq.observation = params.observation;
  seq.T_world_present = scene.egoPose(0.0);
  const Eigen::Isometry3d T_present_world = seq.T_world_present.inverse();

  const std::vector<uint8_t> static_labels = rasteriseStatic(scene, seq.T_world_present, params.grid);
  for (int t = -params.history; t <= params.future; ++t) {
    FrameData f = rasterise(scene, t * dt, dt, seq.T_world_present, params.grid, static_labels);
    f.t = t;
    f.stamp = t * dt;
    f.T_world_ego = scene.egoPose(t * dt);
    seq.frames.push_back(std::move(f));
  }
  for (const FrameData& f : seq.frames) {
    if (f.t > 0) break;
    std::vector<MovableFlow> flows;
    flows.reserve(f.movable.size());
    for (const MovableLabel& m : f.movable) flows.push_back({m.index, m.flow});
    const Eigen::Vector3f sensor = (T_present_world * f.T_world_ego).translation().cast<float>();
    ObservedData o;
    o.t = f.t;
    Sweep sweep = observeSweep(params.grid, f.semantics, flows, sensor, float(-params.scene.lidar_height),
                               params.observation, rng);
    o.voxels = std::move(sweep.voxels);
    o.observed_mask = std::move(sweep.observed_mask);
    seq.observed.push_back(std::move(o));
  }
  for (int j = 1; j <= params.future; ++j) {
    const Eigen::Isometry3d T_prev = scene.egoPose((j - 1) * dt), T_now = scene.egoPose(j * dt);
    const Eigen::Isometry3d T_prev_now = T_prev.inverse() * T_now;
    EgoAction a;
    a.delta = T_prev_now.translation().head<2>();
    a.velocity = a.delta / dt;
    const double dyaw = std::atan2(T_prev_now.linear()(1, 0), T_prev_now.linear()(0, 0));
    a.curvature = a.delta.norm() > 1e-3 ? dyaw / a.delta.norm() : 0.0;
    seq.actions.push_back(a);
    const Eigen::Isometry3d T_present_now = T_present_world * T_now;
    seq.ego_trajectory.push_back(T_present_now.translation().head<2>());
    seq.ego_yaw.push_back(std::atan2(T_present_now.linear()(1, 0), T_present_now.linear()(0, 0)));
  }
  seq.command = commandFromTrajectory(seq.ego_trajectory);
  return seq;
}

namespace {
Eigen::Vector3f flowAt(const std::vector<MovableLabel>& movable, uint32_t idx) {
  const auto it = std::lower_bound(movable.begin(), movable.end(), idx,
                                   [](const MovableLabel& m, uint32_t i) { return m.index < i; });
  return (it != movable.end() && it->index == idx) ? it->flow : Eigen::Vector3f::Zero();
}
}  // namespace

ObservedFrame toObservedFrame(const SequenceData& seq, int t) {
  ObservedFrame out;
  const FrameData* f = seq.frameAt(t);
  out.stamp = f ? f->stamp : t * seq.dt;
  out.T_world_ego = seq.T_world_present;
  out.grid = seq.grid;
  out.occupancy.free_probability = seq.observation.enabled ? 0.1f : 0.02f;
  for (const ObservedData& o : seq.observed)
    if (o.t == t) {
      for (const ObservedVoxel& v : o.voxels)
        out.occupancy.voxels.push_back({v.index, v.cls, v.probability, v.flow});
      out.occupancy.observed_mask = o.observed_mask;
    }
  return out;
}

ForecastFrame toOracleForecast(const SequenceData& seq, const std::string& source_id,
                               uint64_t sequence_number) {
  ForecastFrame out;
  out.source_id = source_id;
  out.sequence = sequence_number;
  out.stamp = 0.0;
  out.dt = seq.dt;
  out.T_world_ego = seq.T_world_present;
  out.grid = seq.grid;
  for (int j = 0; j <= seq.future; ++j) {
    const FrameData* f = seq.frameAt(j);
    if (!f) continue;
    ForecastStep step;
    step.j = uint32_t(j);
    step.occupancy.free_probability = 0.02f;
    for (const SemanticVoxel& v : f->semantics)
      step.occupancy.voxels.push_back(
          {v.index, v.label, 1.0f,
           isMovableClass(v.label) ? flowAt(f->movable, v.index) : Eigen::Vector3f::Zero()});
    out.steps.push_back(std::move(step));
  }
  return out;
}

}  // namespace occ4d::sim
