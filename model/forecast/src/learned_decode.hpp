#pragma once
// Internal: the learned forecaster's post-processing, the network's output decoded into forecast
// voxels (docs/LEARNED.md): calibrated movable columns, their class and layers from the present
// object they come from, steps past the network's horizon, flow linking and the union with the
// kinematic forecaster's movers. Its own header so that tests/forecast can check each step.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/forecast/learned.hpp"

namespace occ4d::forecast::learned {

using L = LearnedLayout;

/// BEV columns of the network's grid; a column is x * kNy + y.
constexpr int kCols = L::kNx * L::kNy;

/// Steps past the network's kSteps (up to twice as many; the planner asks for 6 = 3 s) move its
/// last step's objects on by their mean flow.
constexpr int kMaxSteps = 2 * L::kSteps;

inline float sigmoid(float v) { return 1.0f / (1.0f + std::exp(-v)); }

/// What the network was trained on beyond Forecaster::checkRequest: GridSpec::coarse(), at most
/// kMaxSteps steps of kDt; a Status naming the mismatch otherwise.
Status checkTrainedRequest(const Horizon& horizon, const GridSpec& grid);

/// The network's output (kOutChannels, kNx, kNy) by step and channel; steps past kSteps read
/// step kSteps.
struct NetworkOutput {
  const std::vector<float>& data;
  const float* channel(uint32_t j, int c) const {
    j = std::min(j, uint32_t(L::kSteps));
    return data.data() + (size_t(j - 1) * L::kPerStep + size_t(c)) * kCols;
  }
};

/// The present on the output grid: the present frame's own voxels when grids agree, else each
/// output cell once with its most probable report.
void presentOnGrid(const ObservedFrame& present, const GridSpec& grid,
                   std::vector<VoxelReport>& present_voxels);

/// The present's movable columns as the decoder reads them. Per column of the grid: the class of
/// the nearest present movable column (4-connected steps, breadth-first from all of them; 0 when
/// nothing movable is seen), which column that is and how far; per present object (8-connected
/// group of present movable columns, with object_heights) its lowest and highest observed layer.
struct PresentColumns {
  std::vector<uint8_t> nearest_cls;
  std::vector<int> nearest_src, nearest_d;
  std::vector<int> obj_of;                     ///< per present movable column: its object
  std::vector<std::pair<int, int>> obj_range;  ///< per object: lowest, highest layer
  std::vector<float> best_p;                   ///< per column: most probable present movable voxel
  std::vector<int8_t> col_lo, col_hi;          ///< per column: lowest, highest movable layer

  /// Rebuilds the tables from `present_voxels` (on `grid`, GridSpec::coarse()); reuses the buffers.
  void build(const std::vector<VoxelReport>& present_voxels, const GridSpec& grid, bool object_heights);

  /// The layers [z0, z1) of an object at present column `col` (the flow followed back), when it is
  /// within `radius` columns of a present object; false otherwise.
  bool layersAt(int col, int radius, int& z0, int& z1) const {
    const int src = nearest_src[size_t(col)];
    if (src < 0 || nearest_d[size_t(col)] > radius) return false;
    const std::pair<int, int>& r = obj_range[size_t(obj_of[size_t(src)])];
    z0 = r.first;
    z1 = r.second + 1;
    return true;
  }
};

/// Per column of the network's last step: the motion (columns per step, x and y) of the emitted
/// object it belongs to, objects being the 8-connected groups of emitted columns. The flow is
/// backward centripetal (from a voxel to its instance's centre one step earlier), so one column's
/// flow also holds its offset from the centre; the mean over an object's columns is minus the
/// object's motion per step.
struct PastHorizonMotion {
  std::vector<int> group;               ///< per column of step kSteps: group id, -1 = not emitted
  std::vector<Eigen::Vector2f> motion;  ///< per group: columns per step (x, y)

  /// Empty unless `horizon_steps` > kSteps; reuses the buffers.
  void build(const NetworkOutput& net, const LearnedParams& params, const GridSpec& grid,
             uint32_t horizon_steps);
};

/// Step j's voxels: the present's static ones (`present_voxels`), then each calibrated movable
/// column of the network's step min(j, kSteps) (moved on past the horizon by `motion`), its class
/// that of the present column nearest where its flow followed back leads, its layers that
/// object's (object_heights) or the network's, skipping the cells of `static_cell`.
void emitNetworkStep(OccupancyGrid& occ, uint32_t j, const NetworkOutput& net,
                     const std::vector<VoxelReport>& present_voxels, const PresentColumns& present,
                     const PastHorizonMotion& motion, const std::vector<uint8_t>& static_cell,
                     const GridSpec& grid, const LearnedParams& params);

/// Flow that the instance grouping can follow. occ4d::metrics::predictInstances (VPQ_f) and the
/// server give a future voxel the id of the voxel one step earlier at its position + flow, and a
/// cell empty there gives none; the network regresses each column's flow on its own, so its
/// targets often land beside the previous step's voxels. Each movable column of `cur` points
/// instead at the previous step's movable column nearest its own target (within `radius`
/// columns; the nearest listed layer to the voxel's own), or keeps its flow if there is none.
void linkFlow(const GridSpec& grid, const std::vector<VoxelReport>& prev, std::vector<VoxelReport>& cur,
              int radius);

/// The kinematic forecaster's movers (`kin`, its forecast) added to the network's (`out`, steps
/// 1..horizon_steps; step 0 replaced by kin's present with present_from_kinematic): with
/// union_kinematic every one of its movable voxels in a cell the step does not list yet, raising a
/// listed movable voxel's probability to its own; otherwise only more than fallback_radius columns
/// from the network's movable columns, or (persist_stationary) in cells the present observes
/// movable.
void mergeKinematic(ForecastResult& out, const ForecastResult& kin,
                    const std::vector<VoxelReport>& present_voxels, const GridSpec& grid,
                    uint32_t horizon_steps, const LearnedParams& params);

}  // namespace occ4d::forecast::learned
