#pragma once
// Bird's-eye-view layers the planner costs trajectories against (ST-P3 / Drive-OccWorld: one BEV
// map per future timestep, 200 x 200 at 0.5 m over +-50 m in the reference). Everything here is in
// the ego frame of the present timestep: x forward, y left, origin at the ego reference point.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d/model/grid.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d::planner {

/// Per-cell values, indexed (ix, iy): ix along x (forward), iy along y (left).
using BevArray = Eigen::Array<float, Eigen::Dynamic, Eigen::Dynamic>;

struct BevGrid {
  Eigen::Vector2d origin{-50.0, -50.0};  ///< min corner (m), present ego frame
  double resolution = 0.5;               ///< cell edge (m)
  Eigen::Vector2i dims{200, 200};        ///< cells along x, y

  Status isValid() const;
  /// Cell containing p_ego (may lie outside; check with containsCell).
  Eigen::Vector2i cellOf(const Eigen::Vector2d& p_ego) const;
  bool containsCell(int ix, int iy) const { return ix >= 0 && iy >= 0 && ix < dims.x() && iy < dims.y(); }
  Eigen::Vector2d centerOf(int ix, int iy) const {
    return origin + resolution * Eigen::Vector2d(ix + 0.5, iy + 0.5);
  }
  bool operator==(const BevGrid& o) const {
    return origin == o.origin && resolution == o.resolution && dims == o.dims;
  }
};

/// One future timestep rasterised to BEV. All maps are probabilities in [0, 1].
struct BevLayer {
  double t = 0.0;           ///< s after the present (layer of future step j is at j * dt)
  BevArray movable_prob;    ///< max P(occupied) of a movable (GMO) voxel in the column
  BevArray driveable_prob;  ///< max P(occupied) of a driveable-surface voxel in the column
  BevArray occupied_prob;   ///< volume: max P(occupied) of any obstacle (non-ground) voxel in the column
  /// What the ground of the column is known to be: max P(occupied) of a voxel of a static class
  /// (ground or static obstacle; movables hide the ground, they do not show it). A cell with
  /// driveable_prob below the threshold is off-road only where this is at or above it; elsewhere
  /// the ground is unknown (never observed, or only free space above it: free space says nothing
  /// about whether the ground is road) and costs PlannerParams::unknown_road_cost of an off-road
  /// cell. Empty: every cell is known (hand-made scenes, and scenes before the tri-state).
  BevArray known_prob;

  /// All three maps sized dims and zero (free, nothing driveable); known_prob empty (all known).
  static BevLayer empty(const BevGrid& grid, double t);
};

/// What the planner plans on: the future layers j = 1..f in time order, on one grid.
struct PlanningScene {
  BevGrid grid;
  std::vector<BevLayer> layers;

  /// Sizes agree with the grid, values are finite and in [0, 1], times are > 0 and increasing.
  Status isValid() const;
};

/// A 3D occupied voxel given to the rasteriser, already in the present ego frame.
struct BevVoxel {
  Eigen::Vector3f p_ego = Eigen::Vector3f::Zero();  ///< voxel centre (m)
  uint8_t cls = 0;                                  ///< semantic class 1..16
  float probability = 1.0f;                         ///< P(occupied)
};

/// Which voxels a column collapses: the height band the ego's body sweeps, in the present ego
/// frame (origin at the LiDAR, 1.84 m above the road; docs/PLANNER.md "Overhead clearance").
struct RasterParams {
  float z_min = -5.0f;  ///< voxels with centre below are ignored
  /// And above: overhead structure the ego drives under (tree crowns over the road, bridges,
  /// signs). 0.5 m above the LiDAR is 2.34 m above the road, about 0.7 m over a car's roof (a
  /// nuScenes Renault Zoe is 1.56 m tall); an obstacle reaching lower than that still has voxels
  /// inside the band. A crown that alone said "occupied, not road" over a road the LiDAR did not
  /// see made the planner brake for it.
  float z_max = 0.5f;
  Status isValid() const;
};

/// Height-collapse (max probability per column and per group) of voxels of xy edge `voxel_xy` (m)
/// into a layer at time t. A voxel writes to every cell its xy square overlaps, so grids coarser or
/// finer than the BEV cell (0.512 m vs 0.5 m) leave no holes; the cost is a dilation of at most one
/// cell, on the safe side. Ground classes (driveable, other flat, sidewalk, terrain) are not volume.
BevLayer rasterizeVoxels(const BevGrid& grid, double t, const std::vector<BevVoxel>& voxels, float voxel_xy,
                         const RasterParams& params = {});

/// Same for a frame's occupancy on its GridSpec, when that frame's ego frame is the present one
/// (true for every step of a ForecastFrame).
BevLayer rasterizeOccupancy(const BevGrid& grid, double t, const GridSpec& spec,
                            const OccupancyGrid& occupancy, const RasterParams& params = {});

/// One future step of forecast occupancy as the planner takes it: occupied voxels with class and
/// probability, in the present ego frame. What a fused map layer, a forecaster's step or a
/// ground-truth future frame becomes before planning.
struct ForecastLayer {
  double t = 0.0;                ///< s after the present
  std::vector<BevVoxel> voxels;  ///< occupied voxels (free space is not listed)
  float voxel_xy = 0.5f;         ///< xy edge of the voxels (m)
};

/// A step's occupancy on its grid as a ForecastLayer. `T_present_grid` takes the grid's frame
/// (the ego frame the step was forecast in) into the present ego frame: identity for the steps of
/// a ForecastFrame planned from its own ego pose; a rollout planning from a later pose passes the
/// inverse of that pose. Indices outside the grid are skipped; non-square voxels take the larger
/// xy edge so that no BEV cell is left uncovered.
ForecastLayer forecastLayerFromOccupancy(
    double t, const GridSpec& spec, const OccupancyGrid& occupancy,
    const Eigen::Isometry2d& T_present_grid = Eigen::Isometry2d::Identity());

/// The one way from forecast layers to the BEV layers the planner plans on, used by the server's
/// plan, check and rollout and by occ4d-plan-eval: each layer height-collapsed onto `grid` by
/// rasterizeVoxels, in the order given. The result is checked by PlanningScene::isValid when the
/// planner takes it (times must be > 0 and increasing).
PlanningScene planningSceneFromLayers(const BevGrid& grid, const std::vector<ForecastLayer>& layers,
                                      const RasterParams& params = {});

}  // namespace occ4d::planner
