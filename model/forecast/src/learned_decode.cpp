#include "learned_decode.hpp"

#include <deque>
#include <limits>
#include <string>

#include "dense_index.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::forecast::learned {
namespace {

/// Labels with `id` the 8-connected group of BEV columns that `start` belongs to: the columns
/// `member` accepts that `label` has not labelled yet (`label` < 0), calling visit(column) once
/// for each (`stack`: the caller's scratch).
template <typename Member, typename Visit>
void labelGroup(int start, int id, std::vector<int>& label, std::vector<int>& stack, const Member& member,
                const Visit& visit) {
  label[size_t(start)] = id;
  stack.assign(1, start);
  while (!stack.empty()) {
    const int c = stack.back();
    stack.pop_back();
    visit(c);
    const int x = c / L::kNy, y = c % L::kNy;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= L::kNx || ny >= L::kNy) continue;
        const int m = nx * L::kNy + ny;
        if (label[size_t(m)] >= 0 || !member(m)) continue;
        label[size_t(m)] = id;
        stack.push_back(m);
      }
  }
}

// For each target column of step j: the network column of step s = min(j, kSteps) that lands
// there (moved on by `motion` past the horizon), the most probable one when several do.
void pickSources(uint32_t j, const NetworkOutput& net, const PastHorizonMotion& motion,
                 const LearnedParams& params, std::vector<int>& source, std::vector<float>& source_p) {
  const uint32_t s = std::min(j, uint32_t(L::kSteps));  // the network step this one comes from
  const float k = float(j - s);                         // steps moved on past it
  const float* logit = net.channel(s, 0);
  source.assign(kCols, -1);
  source_p.assign(kCols, -1.0f);
  for (int col = 0; col < kCols; ++col) {
    const float p = sigmoid(logit[col] - params.logit_offset);
    if (!(p >= params.emit_threshold)) continue;
    int target = col;
    if (j > s) {
      const Eigen::Vector2f& m = motion.motion[size_t(motion.group[size_t(col)])];
      const int tx = col / L::kNy + int(std::lround(k * m.x())),
                ty = col % L::kNy + int(std::lround(k * m.y()));
      if (tx < 0 || ty < 0 || tx >= L::kNx || ty >= L::kNy) continue;
      target = tx * L::kNy + ty;
    }
    if (p > source_p[size_t(target)]) {
      source_p[size_t(target)] = p;
      source[size_t(target)] = col;
    }
  }
}

// The present column network column `col` of step s comes from: its flow followed back step by
// step to the present.
int presentColumnOf(int col, uint32_t s, const NetworkOutput& net, const GridSpec& grid) {
  const float cell_x = grid.voxel_size.x(), cell_y = grid.voxel_size.y();
  const int x = col / L::kNy, y = col % L::kNy;
  float px = float(x) + 0.5f, py = float(y) + 0.5f;
  for (uint32_t t = s; t >= 1; --t) {
    const int cx = std::clamp(int(px), 0, L::kNx - 1), cy = std::clamp(int(py), 0, L::kNy - 1);
    px += net.channel(t, 1)[cx * L::kNy + cy] * L::kFlowScale / cell_x;
    py += net.channel(t, 2)[cx * L::kNy + cy] * L::kFlowScale / cell_y;
  }
  const int cx = std::clamp(int(px), 0, L::kNx - 1), cy = std::clamp(int(py), 0, L::kNy - 1);
  return cx * L::kNy + cy;
}

}  // namespace

Status checkTrainedRequest(const Horizon& horizon, const GridSpec& grid) {
  if (grid != GridSpec::coarse())
    return Status::error(
        "the learned forecaster runs on the grid it was trained on: 200x200x16 at 0.512 m x "
        "0.512 m x 0.5 m from (-51.2, -51.2, -5) (GridSpec::coarse())");
  if (horizon.steps > uint32_t(kMaxSteps))
    return Status::error("the learned forecaster forecasts at most " + std::to_string(kMaxSteps) +
                         " steps (its network predicts " + std::to_string(L::kSteps) + "), got " +
                         std::to_string(horizon.steps));
  if (std::abs(horizon.dt - L::kDt) > 1e-6)
    return Status::error("the learned forecaster was trained at dt = 0.5 s, got " +
                         std::to_string(horizon.dt));
  return Status::success();
}

void presentOnGrid(const ObservedFrame& present, const GridSpec& grid,
                   std::vector<VoxelReport>& present_voxels) {
  present_voxels.clear();
  if (present.grid == grid) {
    present_voxels = present.occupancy.voxels;
    return;
  }
  detail::DenseIndex& map = detail::DenseIndex::forThread(0, grid.numVoxels());
  detail::ClearOnExit clear{map};
  for (const VoxelReport& v : present.occupancy.voxels) {
    const auto cell = grid.indexOf(present.grid.centerOfIndex(v.index));
    if (!cell) continue;
    const uint32_t s = map.get(*cell);
    if (s == 0) {
      present_voxels.push_back(v);
      present_voxels.back().index = *cell;
      map.set(*cell, uint32_t(present_voxels.size()));
    } else if (v.probability > present_voxels[s - 1].probability) {
      present_voxels[s - 1] = v;
      present_voxels[s - 1].index = *cell;
    }
  }
}

void PresentColumns::build(const std::vector<VoxelReport>& present_voxels, const GridSpec& grid,
                           bool object_heights) {
  nearest_cls.assign(kCols, 0);
  best_p.assign(kCols, -1.0f);
  nearest_src.assign(kCols, -1);
  nearest_d.assign(kCols, std::numeric_limits<int>::max());
  col_lo.assign(kCols, int8_t(L::kNz));
  col_hi.assign(kCols, int8_t(-1));
  std::deque<int> queue;
  for (const VoxelReport& v : present_voxels) {
    if (!isMovableClass(v.cls)) continue;
    const Eigen::Vector3i c = grid.cellOfIndex(v.index);
    const int col = c.x() * L::kNy + c.y();
    if (best_p[size_t(col)] < 0.0f) {
      queue.push_back(col);
      nearest_src[size_t(col)] = col;
      nearest_d[size_t(col)] = 0;
    }
    if (v.probability > best_p[size_t(col)]) {
      best_p[size_t(col)] = v.probability;
      nearest_cls[size_t(col)] = v.cls;
    }
    col_lo[size_t(col)] = int8_t(std::min(int(col_lo[size_t(col)]), c.z()));
    col_hi[size_t(col)] = int8_t(std::max(int(col_hi[size_t(col)]), c.z()));
  }
  // Present objects: 8-connected groups of present movable columns, each with the lowest and
  // highest layer observed over the group.
  obj_of.assign(kCols, -1);
  obj_range.clear();
  if (object_heights) {
    std::vector<int> stack;
    for (const int start : queue) {
      if (obj_of[size_t(start)] >= 0) continue;
      const int id = int(obj_range.size());
      std::pair<int, int> range(L::kNz, -1);
      labelGroup(
          start, id, obj_of, stack, [&](int m) { return col_hi[size_t(m)] >= 0; },
          [&](int c) {
            range.first = std::min(range.first, int(col_lo[size_t(c)]));
            range.second = std::max(range.second, int(col_hi[size_t(c)]));
          });
      obj_range.push_back(range);
    }
  }
  // Multi-source breadth-first search over the present movable columns.
  while (!queue.empty()) {
    const int col = queue.front();
    queue.pop_front();
    const int x = col / L::kNy, y = col % L::kNy;
    const int nb[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
    for (const auto& n : nb) {
      if (n[0] < 0 || n[1] < 0 || n[0] >= L::kNx || n[1] >= L::kNy) continue;
      const int m = n[0] * L::kNy + n[1];
      if (nearest_cls[size_t(m)] != 0) continue;
      nearest_cls[size_t(m)] = nearest_cls[size_t(col)];
      nearest_src[size_t(m)] = nearest_src[size_t(col)];
      nearest_d[size_t(m)] = nearest_d[size_t(col)] + 1;
      queue.push_back(m);
    }
  }
}

void PastHorizonMotion::build(const NetworkOutput& net, const LearnedParams& params, const GridSpec& grid,
                              uint32_t horizon_steps) {
  const float cell_x = grid.voxel_size.x(), cell_y = grid.voxel_size.y();
  group.assign(kCols, -1);
  motion.clear();
  if (horizon_steps <= uint32_t(L::kSteps)) return;
  const float* logit = net.channel(L::kSteps, 0);
  const float* fx = net.channel(L::kSteps, 1);
  const float* fy = net.channel(L::kSteps, 2);
  std::vector<int> stack;
  for (int col = 0; col < kCols; ++col) {
    if (group[size_t(col)] >= 0 || !(sigmoid(logit[col] - params.logit_offset) >= params.emit_threshold))
      continue;
    const int id = int(motion.size());
    Eigen::Vector2d sum(0.0, 0.0);
    int n = 0;
    labelGroup(
        col, id, group, stack,
        [&](int m) { return sigmoid(logit[m] - params.logit_offset) >= params.emit_threshold; },
        [&](int c) {
          sum += Eigen::Vector2d(fx[c], fy[c]);
          ++n;
        });
    const Eigen::Vector2d mean = sum / double(n) * double(L::kFlowScale);
    motion.emplace_back(float(-mean.x() / cell_x), float(-mean.y() / cell_y));
  }
}

void emitNetworkStep(OccupancyGrid& occ, uint32_t j, const NetworkOutput& net,
                     const std::vector<VoxelReport>& present_voxels, const PresentColumns& present,
                     const PastHorizonMotion& motion, const std::vector<uint8_t>& static_cell,
                     const GridSpec& grid, const LearnedParams& params) {
  thread_local std::vector<int> source;  // per target column: source column at step s, -1 = none
  thread_local std::vector<float> source_p;
  // Static classes stay in the world frame: unchanged in the present ego frame.
  for (const VoxelReport& v : present_voxels)
    if (!isMovableClass(v.cls)) occ.voxels.push_back(v);
  const uint32_t s = std::min(j, uint32_t(L::kSteps));  // the network step this one comes from
  const float* fx = net.channel(s, 1);
  const float* fy = net.channel(s, 2);
  const float* top = net.channel(s, 3);
  const float* bot = net.channel(s, 4);
  pickSources(j, net, motion, params, source, source_p);
  for (int target = 0; target < kCols; ++target) {
    const int col = source[size_t(target)];
    if (col < 0) continue;
    const float p = source_p[size_t(target)];
    const Eigen::Vector3f flow(fx[col] * L::kFlowScale, fy[col] * L::kFlowScale, 0.0f);
    // Follow the flow back to the present to pick the class.
    const int now = presentColumnOf(col, s, net, grid);
    uint8_t cls = present.nearest_cls[size_t(now)];
    if (cls == 0) cls = uint8_t(SemanticClass::kCar);
    // Layers [z0, z1): the present object's it came from (object_heights), else the network's.
    int z1 = std::clamp(int(std::lround(top[col] * L::kNz)), 1, L::kNz);
    int z0 = std::clamp(int(std::lround(bot[col] * L::kNz)), 0, z1 - 1);
    if (params.object_heights) present.layersAt(now, params.height_radius, z0, z1);
    const int tx = target / L::kNy, ty = target % L::kNy;
    for (int z = z0; z < z1; ++z) {
      VoxelReport v;
      v.index = grid.linearIndex({tx, ty, z});
      if (static_cell[v.index]) continue;
      v.cls = cls;
      v.probability = p;
      v.flow = flow;
      occ.voxels.push_back(v);
    }
  }
}

void linkFlow(const GridSpec& grid, const std::vector<VoxelReport>& prev, std::vector<VoxelReport>& cur,
              int radius) {
  thread_local std::vector<uint16_t> layers_prev;  // per column: bit z set = movable voxel at t-1
  thread_local std::vector<int> target;            // per column of cur: column to point at, -1 = keep
  layers_prev.assign(kCols, 0);
  target.assign(kCols, -2);
  for (const VoxelReport& v : prev)
    if (isMovableClass(v.cls)) {
      const Eigen::Vector3i c = grid.cellOfIndex(v.index);
      layers_prev[size_t(c.x() * L::kNy + c.y())] |= uint16_t(1u << c.z());
    }
  const float sx = grid.voxel_size.x(), sy = grid.voxel_size.y();
  for (VoxelReport& v : cur) {
    if (!isMovableClass(v.cls) || !v.flow.allFinite()) continue;
    const Eigen::Vector3i c = grid.cellOfIndex(v.index);
    const int col = c.x() * L::kNy + c.y();
    if (target[size_t(col)] == -2) {
      // The columns of one step share their flow in x, y: one search per column.
      const float x = float(c.x()) + 0.5f + v.flow.x() / sx, y = float(c.y()) + 0.5f + v.flow.y() / sy;
      const int cx = int(std::floor(x)), cy = int(std::floor(y));
      int best = -1;
      float best_d = std::numeric_limits<float>::max();
      for (int dx = -radius; dx <= radius; ++dx)
        for (int dy = -radius; dy <= radius; ++dy) {
          const int nx = cx + dx, ny = cy + dy;
          if (nx < 0 || ny < 0 || nx >= L::kNx || ny >= L::kNy || !layers_prev[size_t(nx * L::kNy + ny)])
            continue;
          const float ex = float(nx) + 0.5f - x, ey = float(ny) + 0.5f - y;
          if (ex * ex + ey * ey < best_d) {
            best_d = ex * ex + ey * ey;
            best = nx * L::kNy + ny;
          }
        }
      target[size_t(col)] = best;
    }
    const int t = target[size_t(col)];
    if (t < 0) continue;
    const unsigned bits = layers_prev[size_t(t)];
    int z = -1;
    for (int k = 0; k < L::kNz; ++k)
      if (((bits >> k) & 1u) && (z < 0 || std::abs(k - c.z()) < std::abs(z - c.z()))) z = k;
    v.flow = grid.centerOfIndex(grid.linearIndex({t / L::kNy, t % L::kNy, z})) - grid.centerOfIndex(v.index);
  }
}

void mergeKinematic(ForecastResult& out, const ForecastResult& kin,
                    const std::vector<VoxelReport>& present_voxels, const GridSpec& grid,
                    uint32_t horizon_steps, const LearnedParams& params) {
  if (params.present_from_kinematic && !kin.frame.steps.empty())
    out.frame.steps[0].occupancy = kin.frame.steps[0].occupancy;
  const int r = params.fallback_radius;
  // Without the union: which cells the present observes movable (persist_stationary) and,
  // per step, which columns lie within r of the network's (near_net). The union reads neither.
  const bool by_distance = !params.union_kinematic;
  thread_local std::vector<uint8_t> present_mov, near_net;
  if (by_distance) {
    present_mov.assign(size_t(grid.numVoxels()), 0);
    for (const VoxelReport& v : present_voxels)
      if (isMovableClass(v.cls)) present_mov[v.index] = 1;
  }
  detail::DenseIndex& cells = detail::DenseIndex::forThread(0, grid.numVoxels());  // cells listed
  detail::ClearOnExit clear{cells};
  for (uint32_t j = 1; j <= horizon_steps && j < kin.frame.steps.size(); ++j) {
    std::vector<VoxelReport>& vox = out.frame.steps[j].occupancy.voxels;
    if (by_distance) near_net.assign(kCols, 0);
    for (size_t i = 0; i < vox.size(); ++i) {
      const VoxelReport& v = vox[i];
      cells.set(v.index, uint32_t(i + 2));
      if (!by_distance || !isMovableClass(v.cls)) continue;
      const Eigen::Vector3i c = grid.cellOfIndex(v.index);
      for (int x = std::max(0, c.x() - r); x <= std::min(L::kNx - 1, c.x() + r); ++x)
        for (int y = std::max(0, c.y() - r); y <= std::min(L::kNy - 1, c.y() + r); ++y)
          near_net[size_t(x * L::kNy + y)] = 1;
    }
    for (const VoxelReport& v : kin.frame.steps[j].occupancy.voxels) {
      if (!isMovableClass(v.cls) || v.index >= grid.numVoxels()) continue;
      // The kinematic forecaster keeps this voxel where it is now (a stationary object), or
      // every mover of it joins the network's.
      const bool everywhere = !by_distance || (params.persist_stationary && present_mov[v.index]);
      if (const uint32_t k = cells.get(v.index)) {
        VoxelReport& listed = vox[k - 2];
        if (everywhere && isMovableClass(listed.cls))
          listed.probability = std::max(listed.probability, v.probability);
        continue;
      }
      const Eigen::Vector3i c = grid.cellOfIndex(v.index);
      if (!everywhere && near_net[size_t(c.x() * L::kNy + c.y())]) continue;
      vox.push_back(v);
      cells.set(v.index, uint32_t(vox.size() + 1));
    }
    cells.clear();
  }
}

}  // namespace occ4d::forecast::learned
