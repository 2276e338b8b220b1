#pragma once
// What occ4d-plan-eval and occ4d-plan-data share: where a sequence's future BEV layers come from
// (the ground truth or a forecaster run on the observed history), the ego state the planner starts
// from, and the ground-truth movable occupancy the collision metric reads.

#include <memory>
#include <string>
#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/metrics/planning.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/sim/sequence.hpp"

namespace occ4d::tools {

/// One source of future occupancy: `oracle` (the ground-truth future: inflated movable boxes as
/// movable, driveable-surface voxels as road, every non-ground voxel as volume), or a forecaster by
/// name run on the observed history with no action condition (the planner's own future is what
/// is being chosen, so the ground truth must not leak).
struct LayerSource {
  std::string name;
  std::unique_ptr<forecast::Forecaster> forecaster;  ///< null for the oracle
};
StatusOr<LayerSource> makeLayerSource(const std::string& name);

/// The BEV layers j = 1..f of `seq` from `src`, built by planner::planningSceneFromLayers (the
/// function the server plans on), or why not.
StatusOr<planner::PlanningScene> sceneFor(const LayerSource& src, const planner::BevGrid& bev,
                                          const sim::SequenceData& seq);

/// Present speed and curvature from the poses at t = -1 and t = 0 over their recorded stamps (the
/// ego status ST-P3's sampler starts from), and the acceleration from t = -2, -1, 0.
planner::EgoState egoState(const sim::SequenceData& seq);

/// Ground-truth movable occupancy of the future frames j = 1..f, for the collision metric.
std::vector<metrics::BevOccupancy> groundTruthBev(const sim::SequenceData& seq);

}  // namespace occ4d::tools
