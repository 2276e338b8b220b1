#include "occ4d/forecast/kinematic.hpp"

#include "dense_index.hpp"
#include "kinematic_movers.hpp"
#include "kinematic_raster.hpp"
#include "kinematic_tracking.hpp"

namespace occ4d::forecast {

// The kinematic forecaster's algorithm (docs/FORECASTER.md): instances per history frame, chained
// into tracks (kinematic_tracking); the tracks alive now become movers with their motion
// (kinematic_movers); each step, the movers rolled out and rasterised over the static base
// (kinematic_raster).
Status KinematicForecaster::forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                                     const Horizon& horizon, const GridSpec& grid,
                                     ForecastResult& out) const {
  if (Status st = checkRequest(history, action, horizon, grid); !st.ok()) return st;
  const KinematicParams& prm = params_;
  const ObservedFrame& present = history.back();

  std::vector<FrameInstances> frames(history.size());
  for (size_t k = 0; k < history.size(); ++k) frames[k] = extractInstances(history[k], prm.instances);
  const std::vector<kinematic::Track> tracks = kinematic::trackInstances(history, frames, horizon.dt, prm);
  const kinematic::Movers movers = kinematic::makeMovers(history, frames, tracks, prm);

  detail::prepareResult(out, horizon.steps);
  ForecastFrame& frame = out.frame;
  frame.source_id = std::string(name());
  frame.stamp = present.stamp;
  frame.dt = horizon.dt;
  frame.T_world_ego = present.T_world_ego;
  frame.grid = grid;
  out.T_world_ego_future = egoFuturePoses(history, action, horizon, prm.ego);

  const detail::CellMapper mapper(grid);
  const std::vector<VoxelReport> base = kinematic::staticBase(present, grid, mapper);
  const kinematic::PresentObservation observed_now(present, grid);
  const std::vector<std::vector<Eigen::Vector3d>> centres =
      kinematic::nominalCentres(movers.movers, horizon.steps, horizon.dt);
  detail::DenseIndex& dyn_map = detail::DenseIndex::forThread(1, grid.numVoxels());
  detail::ClearOnExit clear_dyn{dyn_map};
  kinematic::Splatter splat(dyn_map, grid.numVoxels());
  for (uint32_t j = 0; j <= horizon.steps; ++j) {
    for (const kinematic::Mover& m : movers.movers)
      kinematic::splatMover(splat, m, movers.voxelsOf(m, frames.back()), j, horizon.dt, mapper, prm);
    kinematic::emitStep(frame.steps[j], j, base, splat, movers.movers, centres, observed_now,
                        present.occupancy.free_probability, grid, prm);
    splat.clear();
  }
  out.instances = kinematic::instanceForecasts(movers.movers, centres);
  return {};
}

}  // namespace occ4d::forecast
