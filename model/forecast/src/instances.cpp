#include "occ4d/forecast/instances.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "occ4d/model/classes.hpp"

namespace occ4d::forecast {
namespace {

int findRoot(std::vector<int32_t>& parent, int32_t a) {
  while (parent[a] != a) {
    parent[a] = parent[parent[a]];  // path halving
    a = parent[a];
  }
  return a;
}

}  // namespace

FrameInstances extractInstances(const ObservedFrame& frame, const InstanceParams& params) {
  FrameInstances out;
  const GridSpec& g = frame.grid;
  std::vector<MovableVoxel> movable;
  movable.reserve(frame.occupancy.voxels.size() / 8);
  for (const VoxelReport& v : frame.occupancy.voxels) {
    if (!isMovableClass(v.cls) || int64_t(v.index) >= g.numVoxels()) continue;
    if (!v.flow.allFinite() || !(v.probability >= 0.0f && v.probability <= 1.0f)) continue;
    MovableVoxel m;
    m.p_ego = g.centerOfIndex(v.index);
    m.flow = v.flow;
    m.probability = v.probability;
    m.cls = v.cls;
    movable.push_back(m);
  }
  if (movable.empty()) return out;

  // Vote grid over the frame's extent plus a margin for centres just outside it (flow of an
  // object leaving the grid). Votes past the margin are clamped to the border cells.
  const double cell = std::max(params.vote_cell_m, 1.05 * double(std::max(g.voxel_size.x(), g.voxel_size.y())));
  const double margin = 8.0;
  const double x0 = g.origin.x() - margin, y0 = g.origin.y() - margin;
  const Eigen::Vector3f extent = g.maxCorner() - g.origin;
  const int nx = int(std::ceil((extent.x() + 2 * margin) / cell));
  const int ny = int(std::ceil((extent.y() + 2 * margin) / cell));
  std::vector<int32_t> cell_of(movable.size());
  std::vector<int32_t> parent(size_t(nx) * ny, -1);
  std::vector<int32_t> occupied_cells;
  for (size_t i = 0; i < movable.size(); ++i) {
    const Eigen::Vector3f q = movable[i].p_ego + movable[i].flow;
    const int cx = std::clamp(int(std::floor((q.x() - x0) / cell)), 0, nx - 1);
    const int cy = std::clamp(int(std::floor((q.y() - y0) / cell)), 0, ny - 1);
    const int32_t c = cx * ny + cy;
    cell_of[i] = c;
    if (parent[c] < 0) {
      parent[c] = c;
      occupied_cells.push_back(c);
    }
  }
  // Union 8-connected vote cells (each pair once via the four "forward" neighbours).
  for (int32_t c : occupied_cells) {
    const int cx = c / ny, cy = c % ny;
    const std::array<std::array<int, 2>, 4> nbrs{{{1, 0}, {0, 1}, {1, 1}, {1, -1}}};
    for (const auto& d : nbrs) {
      const int ox = cx + d[0], oy = cy + d[1];
      if (ox < 0 || ox >= nx || oy < 0 || oy >= ny) continue;
      const int32_t o = ox * ny + oy;
      if (parent[o] < 0) continue;
      const int32_t ra = findRoot(parent, c), rb = findRoot(parent, o);
      if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
    }
  }
  // Compact roots to instance ids, then a counting sort of the voxels by instance.
  std::vector<int32_t> id_of_root(size_t(nx) * ny, -1);
  std::vector<int32_t> label(movable.size());
  int32_t n_inst = 0;
  for (size_t i = 0; i < movable.size(); ++i) {
    const int32_t r = findRoot(parent, cell_of[i]);
    if (id_of_root[r] < 0) id_of_root[r] = n_inst++;
    label[i] = id_of_root[r];
  }
  std::vector<uint32_t> start(size_t(n_inst) + 1, 0);
  for (int32_t l : label) ++start[size_t(l) + 1];
  for (int32_t k = 0; k < n_inst; ++k) start[size_t(k) + 1] += start[size_t(k)];
  out.voxels.resize(movable.size());
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  for (size_t i = 0; i < movable.size(); ++i) out.voxels[fill[size_t(label[i])]++] = movable[i];

  out.instances.resize(size_t(n_inst));
  for (int32_t k = 0; k < n_inst; ++k) {
    FrameInstance& inst = out.instances[size_t(k)];
    inst.begin = start[size_t(k)];
    inst.end = start[size_t(k) + 1];
    std::array<int, kNumClasses> votes{};
    Eigen::Vector3d sum_p = Eigen::Vector3d::Zero(), sum_q = Eigen::Vector3d::Zero();
    uint32_t with_flow = 0;
    for (uint32_t i = inst.begin; i < inst.end; ++i) {
      const MovableVoxel& m = out.voxels[i];
      sum_p += m.p_ego.cast<double>();
      sum_q += (m.p_ego + m.flow).cast<double>();
      with_flow += m.flow.squaredNorm() > 1e-8f ? 1u : 0u;
      ++votes[m.cls];
    }
    const double n = double(inst.end - inst.begin);
    inst.centre_ego = sum_p / n;
    inst.vote_ego = sum_q / n;
    inst.has_flow = 2 * with_flow > inst.end - inst.begin;
    inst.cls = int(std::max_element(votes.begin(), votes.end()) - votes.begin());
  }
  return out;
}

}  // namespace occ4d::forecast
