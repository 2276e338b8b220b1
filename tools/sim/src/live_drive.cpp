#include "occ4d/sim/live_drive.hpp"

#include <algorithm>
#include <cmath>

#include "occ4d/model/classes.hpp"

namespace occ4d::sim {

namespace {
SceneParams stretched(SceneParams p, double duration) {
  // The ego covers up to ego_speed_max * duration metres: spread the world over that stretch and
  // scale the traffic with it, so the scene does not empty out behind the first 100 m. Not the
  // pedestrians: a third of them cross the road ahead and would keep the ego waiting.
  const double stretch = p.ego_speed_max * duration;
  const double factor = 1.0 + stretch / (2.0 * p.spawn_radius);
  p.static_reach += stretch;
  p.spawn_radius += stretch;
  p.min_vehicles = int(std::ceil(p.min_vehicles * factor));
  p.max_vehicles = int(std::ceil(p.max_vehicles * factor));
  p.max_parked = int(std::ceil(p.max_parked * factor));
  return p;
}

Eigen::Vector3f flowAt(const std::vector<MovableLabel>& movable, uint32_t idx) {
  const auto it = std::lower_bound(movable.begin(), movable.end(), idx,
                                   [](const MovableLabel& m, uint32_t i) { return m.index < i; });
  return (it != movable.end() && it->index == idx) ? it->flow : Eigen::Vector3f::Zero();
}
}  // namespace

LiveDrive::LiveDrive(const SequenceParams& params, uint64_t seed, uint64_t index, double duration)
    : params_(params), seed_(seed), index_(index) {
  Rng rng(seed, index);
  const int substeps = std::max(1, int(std::ceil(params.dt / 0.1 - 1e-9)));
  steps_ = std::max(1, int(std::floor(duration / params.dt + 1e-9)) + 1);
  scene_ = Scene::generate(stretched(params.scene, duration), rng, -params.warmup, (steps_ - 1) * params.dt,
                           params.dt / substeps);
}

ObservedFrame LiveDrive::observed(int k) const {
  const double t = k * params_.dt;
  const Eigen::Isometry3d T_world_ego = scene_.egoPose(t);
  const FrameData f = rasteriseFrame(scene_, t, params_.dt, T_world_ego, params_.grid);
  std::vector<MovableFlow> flows;
  for (const MovableLabel& m : f.movable) flows.push_back({m.index, m.flow});
  // The noise of frame k has its own stream, so frames can be produced in any order.
  Rng rng(seed_ ^ 0x6c69766564726976ULL, (index_ << 20) + uint64_t(k));
  Sweep sweep = observeSweep(params_.grid, f.semantics, flows, Eigen::Vector3f::Zero(),
                             float(-params_.scene.lidar_height), params_.observation, rng);
  ObservedFrame out;
  out.stamp = t;
  out.T_world_ego = T_world_ego;
  out.grid = params_.grid;
  out.occupancy.free_probability = params_.observation.enabled ? 0.1f : 0.02f;
  for (const ObservedVoxel& v : sweep.voxels)
    out.occupancy.voxels.push_back({v.index, v.cls, v.probability, v.flow});
  out.occupancy.observed_mask = std::move(sweep.observed_mask);
  return out;
}

ForecastFrame LiveDrive::oracle(int k, int future, const std::string& source_id,
                                uint64_t sequence_number) const {
  const double t0 = k * params_.dt;
  ForecastFrame out;
  out.source_id = source_id;
  out.sequence = sequence_number;
  out.stamp = t0;
  out.dt = params_.dt;
  out.T_world_ego = scene_.egoPose(t0);
  out.grid = params_.grid;
  for (int j = 0; j <= future && k + j < steps_; ++j) {
    const FrameData f =
        rasteriseFrame(scene_, t0 + j * params_.dt, params_.dt, out.T_world_ego, params_.grid);
    ForecastStep step;
    step.j = uint32_t(j);
    step.occupancy.free_probability = 0.02f;
    for (const SemanticVoxel& v : f.semantics)
      step.occupancy.voxels.push_back(
          {v.index, v.label, 1.0f,
           isMovableClass(v.label) ? flowAt(f.movable, v.index) : Eigen::Vector3f::Zero()});
    out.steps.push_back(std::move(step));
  }
  return out;
}

}  // namespace occ4d::sim
