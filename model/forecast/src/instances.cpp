#include "occ4d/forecast/instances.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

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
  const double cell =
      std::max(params.vote_cell_m, 1.05 * double(std::max(g.voxel_size.x(), g.voxel_size.y())));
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

std::vector<VoxelReport> fillInstanceBoxes(const ObservedFrame& frame, const InstanceParams& params) {
  const FrameInstances fi = extractInstances(frame, params);
  const GridSpec& g = frame.grid;
  std::vector<VoxelReport> out;
  std::unordered_map<uint32_t, size_t> at;  // cell -> position in out (boxes may overlap)
  for (const FrameInstance& inst : fi.instances) {
    const uint32_t n = inst.end - inst.begin;
    Eigen::Vector2d mean = inst.centre_ego.head<2>();
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    float p_sum = 0.0f, z_lo = 1e9f, z_hi = -1e9f;
    for (uint32_t i = inst.begin; i < inst.end; ++i) {
      const MovableVoxel& m = fi.voxels[i];
      const Eigen::Vector2d d = m.p_ego.head<2>().cast<double>() - mean;
      cov += d * d.transpose();
      p_sum += m.probability;
      z_lo = std::min(z_lo, m.p_ego.z());
      z_hi = std::max(z_hi, m.p_ego.z());
    }
    Eigen::Vector2d axis(1.0, 0.0);
    if (n >= 3) {
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
      axis = es.eigenvectors().col(1);
    }
    const Eigen::Vector2d side(-axis.y(), axis.x());
    double u_lo = 1e9, u_hi = -1e9, v_lo = 1e9, v_hi = -1e9;
    for (uint32_t i = inst.begin; i < inst.end; ++i) {
      const Eigen::Vector2d d = fi.voxels[i].p_ego.head<2>().cast<double>() - mean;
      u_lo = std::min(u_lo, d.dot(axis)), u_hi = std::max(u_hi, d.dot(axis));
      v_lo = std::min(v_lo, d.dot(side)), v_hi = std::max(v_hi, d.dot(side));
    }
    // Voxel centres span the box less half a voxel on each side.
    const double hx = 0.5 * g.voxel_size.x(), hy = 0.5 * g.voxel_size.y();
    u_lo -= hx, u_hi += hx, v_lo -= hy, v_hi += hy;
    const Eigen::Vector3i lo =
        g.cellOf(Eigen::Vector3f(float(mean.x() - std::hypot(u_hi - u_lo, v_hi - v_lo)),
                                 float(mean.y() - std::hypot(u_hi - u_lo, v_hi - v_lo)), z_lo));
    const Eigen::Vector3i hi =
        g.cellOf(Eigen::Vector3f(float(mean.x() + std::hypot(u_hi - u_lo, v_hi - v_lo)),
                                 float(mean.y() + std::hypot(u_hi - u_lo, v_hi - v_lo)), z_hi));
    const float p = p_sum / float(n);
    for (int ix = std::max(0, lo.x()); ix <= std::min(g.dims.x() - 1, hi.x()); ++ix)
      for (int iy = std::max(0, lo.y()); iy <= std::min(g.dims.y() - 1, hi.y()); ++iy) {
        const Eigen::Vector3f c = g.centerOfCell({ix, iy, 0});
        const Eigen::Vector2d d = c.head<2>().cast<double>() - mean;
        const double u = d.dot(axis), v = d.dot(side);
        if (u < u_lo || u > u_hi || v < v_lo || v > v_hi) continue;
        for (int iz = std::max(0, lo.z()); iz <= std::min(g.dims.z() - 1, hi.z()); ++iz) {
          const uint32_t cell = g.linearIndex({ix, iy, iz});
          VoxelReport r;
          r.index = cell;
          r.cls = uint8_t(inst.cls);
          r.probability = p;
          r.flow = (inst.vote_ego - g.centerOfCell({ix, iy, iz}).cast<double>()).cast<float>();
          auto [it, fresh] = at.emplace(cell, out.size());
          if (fresh) {
            out.push_back(r);
          } else if (p > out[it->second].probability) {
            out[it->second] = r;
          }
        }
      }
  }
  return out;
}

}  // namespace occ4d::forecast
