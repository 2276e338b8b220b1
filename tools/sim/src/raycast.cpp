// The ray-cast observation model (sensors "nuscenes32-rays", "pandar64-rays"): every beam of the
// sensor's preset fired at every azimuth step, marched through the frame's voxelised ground truth
// with a 3D DDA (Amanatides & Woo, "A Fast Voxel Traversal Algorithm for Ray Tracing", 1987),
// which is exact for voxelised surfaces: the first occupied voxel a ray enters is its return.
#include <algorithm>
#include <cmath>
#include <limits>

#include "observation_internal.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::sim {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kInf = std::numeric_limits<double>::infinity();
/// state[] of a cell no ray reached, and of a cell a ray crossed before its return; any other
/// value is the class of a return in the cell.
constexpr uint8_t kUnseen = 0, kFree = 0xFF;

/// Where one ray ends: a return (the cell, its class, the range) or none; `free_before` says
/// whether the cells in `crossed` are known free (a return inside the grid, or beyond it on the
/// ground plane within the sensor's range).
struct RayEnd {
  bool hit = false;
  bool free_before = false;
  uint32_t index = 0;
  uint8_t label = 0;
  double range = 0.0;
};

/// Entry and exit parameters of the ray origin + t * dir through the grid's box; t_in > t_out
/// when it misses.
void clipToGrid(const GridSpec& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t_in,
                double* t_out) {
  const Eigen::Vector3d lo = g.origin.cast<double>(), hi = g.maxCorner().cast<double>();
  *t_in = 0.0;
  *t_out = kInf;
  for (int k = 0; k < 3; ++k) {
    if (std::fabs(d[k]) < 1e-12) {
      if (o[k] < lo[k] || o[k] >= hi[k]) *t_in = kInf;
      continue;
    }
    double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    *t_in = std::max(*t_in, a);
    *t_out = std::min(*t_out, b);
  }
}

/// Whether a ray in a ground cell (flat class, surface `surface_z`) between t0 and t1 reaches
/// the surface there; *t_hit is where.
bool reachesGround(double oz, double dz, double t0, double t1, double surface_z, double* t_hit) {
  if (oz + dz * t1 > surface_z) return false;  // passes above the surface in this cell
  *t_hit = (dz < 0.0) ? std::max(t0, (surface_z - oz) / dz) : t0;
  return true;
}

/// Marches the unit ray `d` from `o` through `labels` (dense truth) up to `max_range`: the first
/// non-ground voxel it enters (hit in the middle of its chord through it), or the ground surface
/// where it goes below it; the free cells before it in `crossed` (cleared first).
RayEnd marchRay(const GridSpec& g, const std::vector<uint8_t>& labels, const Eigen::Vector3d& o,
                const Eigen::Vector3d& d, double max_range, double ground_z, std::vector<uint32_t>& crossed) {
  crossed.clear();
  RayEnd end;
  double t_in = 0.0, t_out = 0.0;
  clipToGrid(g, o, d, &t_in, &t_out);
  const double t_end = std::min(t_out, max_range);
  // Beyond the grid the world is flat ground: a descending ray that leaves it returns from there.
  const double t_plane = d.z() < 0.0 ? (ground_z - o.z()) / d.z() : kInf;
  end.free_before = t_out < max_range && t_plane > t_out && t_plane <= max_range;
  if (t_in >= t_end) return end;
  const Eigen::Vector3d vs = g.voxel_size.cast<double>(), org = g.origin.cast<double>();
  // Per axis: the parameter of the next cell boundary, the step between boundaries, the linear
  // index stride of one cell step and the steps left before the ray leaves the grid.
  double t_max[3], t_delta[3];
  int64_t stride[3];
  int left[3];
  const int64_t strides[3] = {int64_t(g.dims.y()) * g.dims.z(), g.dims.z(), 1};
  int64_t idx = 0;
  for (int k = 0; k < 3; ++k) {
    const double p = o[k] + d[k] * t_in;
    const int c = std::clamp(int(std::floor((p - org[k]) / vs[k])), 0, g.dims[k] - 1);
    idx += c * strides[k];
    const bool up = d[k] > 0.0;
    stride[k] = up ? strides[k] : -strides[k];
    left[k] = up ? g.dims[k] - 1 - c : c;
    if (std::fabs(d[k]) < 1e-12) {
      t_max[k] = t_delta[k] = kInf;
      continue;
    }
    t_max[k] = (org[k] + (c + (up ? 1 : 0)) * vs[k] - o[k]) / d[k];
    t_delta[k] = vs[k] / std::fabs(d[k]);
  }
  double t0 = t_in;
  for (;;) {
    int axis = t_max[1] < t_max[0] ? 1 : 0;
    if (t_max[2] < t_max[axis]) axis = 2;
    const double t1 = std::min(t_max[axis], t_end);
    const uint8_t label = labels[size_t(idx)];
    double t_hit = 0.0;
    if (label == 0) {
      crossed.push_back(uint32_t(idx));
    } else if (!isGroundClass(label)) {
      return {true, true, uint32_t(idx), label, 0.5 * (t0 + t1)};
    } else if (reachesGround(o.z(), d.z(), t0, t1, ground_z + groundSurfaceOffset(label), &t_hit)) {
      return {true, true, uint32_t(idx), label, t_hit};
    }
    if (t1 >= t_end || left[axis] == 0) break;
    --left[axis];
    idx += stride[axis];
    t0 = t_max[axis];
    t_max[axis] += t_delta[axis];
  }
  return end;
}

/// The sweep's state per cell (kUnseen, kFree or a return's class) from firing every ray.
/// `hits` gets the cell of every return.
void fireRays(const GridSpec& g, const std::vector<uint8_t>& labels, const Eigen::Vector3f& sensor,
              float ground_z, const ObservationParams& params, Rng& rng, std::vector<uint8_t>& state,
              std::vector<uint32_t>& hits) {
  const LidarPreset preset = lidarPreset(params.sensor);
  const int n_az = int(std::lround(360.0 / preset.azimuth_step_deg));
  std::vector<double> cos_az(static_cast<size_t>(n_az)), sin_az(static_cast<size_t>(n_az));
  for (int k = 0; k < n_az; ++k) {
    cos_az[size_t(k)] = std::cos(k * preset.azimuth_step_deg * kDeg);
    sin_az[size_t(k)] = std::sin(k * preset.azimuth_step_deg * kDeg);
  }
  std::vector<uint32_t> crossed;  // reused by every ray
  crossed.reserve(1024);
  const Eigen::Vector3d o = sensor.cast<double>();
  for (const double el : preset.elevations_deg) {
    const double ce = std::cos(el * kDeg), se = std::sin(el * kDeg);
    for (int k = 0; k < n_az; ++k) {
      const Eigen::Vector3d d(ce * cos_az[size_t(k)], ce * sin_az[size_t(k)], se);
      const RayEnd end = marchRay(g, labels, o, d, preset.max_range, double(ground_z), crossed);
      if (!end.hit && !end.free_before) continue;
      const double range = end.hit ? end.range : preset.max_range;
      if (end.hit && range < preset.min_range) continue;
      const double q = range / preset.max_range;
      const double p_drop = std::min(1.0, params.dropout + params.far_dropout * q * q);
      if (p_drop > 0.0 && rng.bernoulli(p_drop)) continue;
      for (const uint32_t idx : crossed)
        if (state[idx] == kUnseen) state[idx] = kFree;
      if (!end.hit) continue;
      uint32_t idx = end.index;
      if (params.range_noise > 0.0) {
        const double r = range + rng.normal(0.0, params.range_noise);
        const Eigen::Vector3i c = g.cellOf((o + d * r).cast<float>());
        if (!g.containsCell(c)) continue;
        idx = g.linearIndex(c);
      }
      state[idx] = end.label;
      hits.push_back(idx);
    }
  }
}

}  // namespace

Sweep rayCastSweep(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                   const std::vector<MovableFlow>& flows, const Eigen::Vector3f& sensor, float ground_z,
                   const ObservationParams& params, Rng& rng) {
  // Per sweep scratch: the dense truth the rays march through and what they made of each cell.
  std::vector<uint8_t> labels(size_t(grid.numVoxels()), 0), state(size_t(grid.numVoxels()), kUnseen);
  for (const SemanticVoxel& v : semantics) labels[v.index] = v.label;
  std::vector<uint32_t> hits;
  fireRays(grid, labels, sensor, ground_z, params, rng, state, hits);
  std::sort(hits.begin(), hits.end());

  std::vector<ObservedVoxel> returns;
  auto hit = hits.begin();
  for (size_t i = 0; i < state.size(); ++i) {
    if (state[i] == kUnseen || state[i] == kFree) continue;
    ObservedVoxel v;
    v.index = uint32_t(i);
    v.cls = state[i];
    const auto first = hit;
    while (hit != hits.end() && *hit == v.index) ++hit;
    v.returns = uint32_t(hit - first);
    const Eigen::Vector3f rel = grid.centerOfIndex(v.index) - sensor;
    const double q = double(rel.head<2>().norm()) / params.max_range;
    v.probability = float(std::clamp(0.95 - 0.3 * q, 0.5, 1.0));
    if (isMovableClass(v.cls)) v.flow = flowOf(flows, v.index) + flowNoise(params.flow_noise, rng);
    returns.push_back(v);
  }
  const std::vector<ObservedVoxel> ghosts = ghostReturns(grid, sensor, ground_z, params, returns.size(), rng);
  Sweep sweep;
  sweep.voxels = mergeGhosts(returns, ghosts, semantics);
  sweep.observed_mask.assign(size_t((grid.numVoxels() + 7) / 8), 0);
  auto mark = [&](size_t i) { sweep.observed_mask[i / 8] |= uint8_t(1u << (i % 8)); };
  for (size_t i = 0; i < state.size(); ++i)
    if (state[i] != kUnseen) mark(i);
  for (const ObservedVoxel& v : sweep.voxels) mark(v.index);
  return sweep;
}

}  // namespace occ4d::sim
