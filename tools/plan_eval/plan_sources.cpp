#include "plan_sources.hpp"

#include <algorithm>
#include <cmath>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace occ4d::tools {
namespace {

// The oracle layer j: ground-truth semantics (road, volume) and inflated movable labels.
planner::ForecastLayer oracleLayer(const sim::SequenceData& seq, int j) {
  const sim::FrameData& f = *seq.frameAt(j);
  OccupancyGrid occ;
  occ.voxels.reserve(f.semantics.size() + f.movable.size());
  for (const sim::SemanticVoxel& v : f.semantics) {
    VoxelReport r;
    r.index = v.index;
    r.cls = v.label;
    occ.voxels.push_back(r);
  }
  for (const sim::MovableLabel& m : f.movable) {
    VoxelReport r;
    r.index = m.index;
    r.cls = m.cls;
    occ.voxels.push_back(r);
  }
  return planner::forecastLayerFromOccupancy(j * seq.dt, seq.grid, occ);
}

}  // namespace

StatusOr<LayerSource> makeLayerSource(const std::string& name) {
  LayerSource s;
  s.name = name;
  if (name == "oracle") return s;
  auto fc = forecast::makeForecaster(name);
  if (!fc.ok()) return Status::error(fc.status().message + " (or oracle)");
  s.forecaster = std::move(fc).value();
  return s;
}

/// The BEV layers j = 1..f of `seq` from `src`, or why not. Built by
/// planner::planningSceneFromLayers, the function the server plans on.
StatusOr<planner::PlanningScene> sceneFor(const LayerSource& src, const planner::BevGrid& bev,
                                          const sim::SequenceData& seq) {
  std::vector<planner::ForecastLayer> layers;
  if (!src.forecaster) {
    for (int j = 1; j <= seq.future; ++j) layers.push_back(oracleLayer(seq, j));
    return planner::planningSceneFromLayers(bev, layers);
  }
  std::vector<ObservedFrame> history;
  for (int t = -seq.history; t <= 0; ++t) history.push_back(sim::toObservedFrame(seq, t));
  forecast::ForecastResult r;
  const forecast::Status st = src.forecaster->forecast(
      history, ActionCondition{}, forecast::Horizon{uint32_t(seq.future), seq.dt}, seq.grid, r);
  if (!st.ok()) return Status::error(src.name + " forecaster: " + st.message);
  for (int j = 1; j <= seq.future; ++j)
    layers.push_back(
        planner::forecastLayerFromOccupancy(j * seq.dt, r.frame.grid, r.frame.steps.at(size_t(j)).occupancy));
  return planner::planningSceneFromLayers(bev, layers);
}

// Present speed and curvature from the poses at t = -1 and t = 0 (the ego status ST-P3's sampler
// starts from).
planner::EgoState egoState(const sim::SequenceData& seq) {
  const sim::FrameData* prev = seq.frameAt(-1);
  const sim::FrameData* now = seq.frameAt(0);
  planner::EgoState e;
  if (!prev || !now) return e;
  const Eigen::Isometry3d T_now_prev = now->T_world_ego.inverse() * prev->T_world_ego;
  const Eigen::Vector2d d = -T_now_prev.translation().head<2>();
  const double yaw = -std::atan2(T_now_prev.linear()(1, 0), T_now_prev.linear()(0, 0));
  // Recorded frames are not exactly dt apart (nuScenes keyframes 0.45-0.55 s): their stamps say.
  const double gap = now->stamp - prev->stamp > 1e-3 ? now->stamp - prev->stamp : seq.dt;
  e.speed = d.norm() / gap;
  e.curvature = d.norm() > 1e-3 ? std::clamp(2.0 * std::sin(0.5 * yaw) / d.norm(), -1.0, 1.0) : 0.0;
  // Acceleration from the speeds of the last two steps (-2 -> -1 and -1 -> 0), over the time
  // between their midpoints; 0 without a frame at t = -2.
  if (const sim::FrameData* before = seq.frameAt(-2)) {
    const double gap0 = prev->stamp - before->stamp > 1e-3 ? prev->stamp - before->stamp : seq.dt;
    const double v_before =
        (prev->T_world_ego.translation() - before->T_world_ego.translation()).head<2>().norm() / gap0;
    e.acceleration = std::clamp((e.speed - v_before) / (0.5 * (gap + gap0)), -20.0, 20.0);
  }
  return e;
}

std::vector<metrics::BevOccupancy> groundTruthBev(const sim::SequenceData& seq) {
  std::vector<metrics::BevOccupancy> bev;
  for (int j = 1; j <= seq.future; ++j) {
    std::vector<uint32_t> occupied;
    for (const sim::MovableLabel& m : seq.frameAt(j)->movable)
      if (isMovableClass(m.cls)) occupied.push_back(m.index);
    bev.push_back(metrics::bevFromVoxels(seq.grid, occupied));
  }
  return bev;
}

}  // namespace occ4d::tools
