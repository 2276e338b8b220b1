#include "occ4d/planner/bev.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "occ4d/model/classes.hpp"

namespace occ4d::planner {

Status BevGrid::isValid() const {
  std::string why;
  if (!origin.allFinite())
    why = "BEV grid origin must be finite";
  else if (!std::isfinite(resolution) || resolution <= 0.0)
    why = "BEV grid resolution must be > 0";
  else if (dims.x() <= 0 || dims.y() <= 0 || dims.x() > 4096 || dims.y() > 4096)
    why = "BEV grid dims must be in [1, 4096]";
  if (why.empty()) return Status::success();
  return Status::error(why);
}

Eigen::Vector2i BevGrid::cellOf(const Eigen::Vector2d& p_ego) const {
  const Eigen::Vector2d rel = (p_ego - origin) / resolution;
  return {int(std::floor(rel.x())), int(std::floor(rel.y()))};
}

BevLayer BevLayer::empty(const BevGrid& grid, double t) {
  BevLayer l;
  l.t = t;
  l.movable_prob = BevArray::Zero(grid.dims.x(), grid.dims.y());
  l.driveable_prob = BevArray::Zero(grid.dims.x(), grid.dims.y());
  l.occupied_prob = BevArray::Zero(grid.dims.x(), grid.dims.y());
  return l;
}

namespace {
bool mapValid(const BevArray& a, const BevGrid& g, const char* name, size_t j, std::ostringstream& why) {
  if (a.rows() != g.dims.x() || a.cols() != g.dims.y()) {
    why << "layer " << j << " " << name << " is " << a.rows() << "x" << a.cols() << ", grid is " << g.dims.x()
        << "x" << g.dims.y();
    return false;
  }
  // NaN fails both comparisons, so one pass catches NaN, Inf and out-of-range values; no early
  // exit, so that the loop vectorises.
  bool in_range = true;
  const float* v = a.data();
  for (Eigen::Index i = 0; i < a.size(); ++i) in_range &= (v[i] >= 0.0f) & (v[i] <= 1.0f);
  if (!in_range) {
    why << "layer " << j << " " << name << " has values that are not finite probabilities in [0, 1]";
    return false;
  }
  return true;
}
}  // namespace

Status PlanningScene::isValid() const {
  std::ostringstream why;
  const Status grid_status = grid.isValid();
  bool ok = grid_status.ok();
  if (!ok) why << grid_status.message;
  if (ok && layers.empty()) why << "scene has no future layers", ok = false;
  double prev_t = 0.0;
  for (size_t j = 0; ok && j < layers.size(); ++j) {
    const BevLayer& l = layers[j];
    if (!std::isfinite(l.t) || l.t <= prev_t) {
      why << "layer " << j << " time " << l.t << " s must be finite, > 0 and after the previous layer ("
          << prev_t << " s)";
      ok = false;
      break;
    }
    prev_t = l.t;
    ok = mapValid(l.movable_prob, grid, "movable_prob", j, why) &&
         mapValid(l.driveable_prob, grid, "driveable_prob", j, why) &&
         mapValid(l.occupied_prob, grid, "occupied_prob", j, why) &&
         (l.known_prob.size() == 0 || mapValid(l.known_prob, grid, "known_prob", j, why));
  }
  if (ok) return Status::success();
  return Status::error(why.str());
}

namespace {
// Ground classes carry the ego; everything else that is occupied is volume (an obstacle).
bool isGroundClass(int c) { return c == 11 || c == 12 || c == 13 || c == 14; }
}  // namespace

BevLayer rasterizeVoxels(const BevGrid& grid, double t, const std::vector<BevVoxel>& voxels, float voxel_xy,
                         const RasterParams& params) {
  BevLayer layer = BevLayer::empty(grid, t);
  // Voxels say what the ground is where they are; a column none of them claims is unknown.
  layer.known_prob = BevArray::Zero(grid.dims.x(), grid.dims.y());
  const double half = 0.5 * double(voxel_xy);
  // A square that merely touches a cell edge (within 1 mm) does not cover the cell.
  constexpr double kTouch = 1e-3;
  const int nx = grid.dims.x(), ny = grid.dims.y();
  for (const BevVoxel& v : voxels) {
    if (!v.p_ego.allFinite() || !std::isfinite(v.probability)) continue;
    if (v.p_ego.z() < params.z_min || v.p_ego.z() > params.z_max) continue;
    if (!isKnownClass(v.cls) || v.cls == 0) continue;
    const float p = std::clamp(v.probability, 0.0f, 1.0f);
    const double x0 = (double(v.p_ego.x()) - half + kTouch - grid.origin.x()) / grid.resolution;
    const double x1 = (double(v.p_ego.x()) + half - kTouch - grid.origin.x()) / grid.resolution;
    const double y0 = (double(v.p_ego.y()) - half + kTouch - grid.origin.y()) / grid.resolution;
    const double y1 = (double(v.p_ego.y()) + half - kTouch - grid.origin.y()) / grid.resolution;
    const int ix0 = std::max(0, int(std::floor(x0))), ix1 = std::min(nx - 1, int(std::floor(x1)));
    const int iy0 = std::max(0, int(std::floor(y0))), iy1 = std::min(ny - 1, int(std::floor(y1)));
    const bool movable = isMovableClass(v.cls);
    const bool driveable = v.cls == uint8_t(SemanticClass::kDriveableSurface);
    const bool volume = !isGroundClass(v.cls);
    const bool known = !movable;
    for (int iy = iy0; iy <= iy1; ++iy) {
      for (int ix = ix0; ix <= ix1; ++ix) {
        if (movable) layer.movable_prob(ix, iy) = std::max(layer.movable_prob(ix, iy), p);
        if (driveable) layer.driveable_prob(ix, iy) = std::max(layer.driveable_prob(ix, iy), p);
        if (volume) layer.occupied_prob(ix, iy) = std::max(layer.occupied_prob(ix, iy), p);
        if (known) layer.known_prob(ix, iy) = std::max(layer.known_prob(ix, iy), p);
      }
    }
  }
  return layer;
}

ForecastLayer forecastLayerFromOccupancy(double t, const GridSpec& spec, const OccupancyGrid& occupancy,
                                         const Eigen::Isometry2d& T_present_grid) {
  ForecastLayer layer;
  layer.t = t;
  // Non-square voxels: the larger xy edge, so that no cell is left uncovered.
  layer.voxel_xy = std::max(spec.voxel_size.x(), spec.voxel_size.y());
  layer.voxels.reserve(occupancy.voxels.size());
  const bool identity = T_present_grid.matrix() == Eigen::Matrix3d::Identity();
  const int64_t n = spec.numVoxels();
  for (const VoxelReport& r : occupancy.voxels) {
    if (int64_t(r.index) >= n) continue;
    Eigen::Vector3f p = spec.centerOfIndex(r.index);
    if (!identity) {
      const Eigen::Vector2d q = T_present_grid * Eigen::Vector2d(p.x(), p.y());
      p.x() = float(q.x());
      p.y() = float(q.y());
    }
    layer.voxels.push_back({p, r.cls, r.probability});
  }
  return layer;
}

PlanningScene planningSceneFromLayers(const BevGrid& grid, const std::vector<ForecastLayer>& layers,
                                      const RasterParams& params) {
  PlanningScene scene;
  scene.grid = grid;
  scene.layers.reserve(layers.size());
  for (const ForecastLayer& l : layers)
    scene.layers.push_back(rasterizeVoxels(grid, l.t, l.voxels, l.voxel_xy, params));
  return scene;
}

BevLayer rasterizeOccupancy(const BevGrid& grid, double t, const GridSpec& spec,
                            const OccupancyGrid& occupancy, const RasterParams& params) {
  const ForecastLayer layer = forecastLayerFromOccupancy(t, spec, occupancy);
  return rasterizeVoxels(grid, t, layer.voxels, layer.voxel_xy, params);
}

}  // namespace occ4d::planner
