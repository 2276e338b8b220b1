#pragma once
// Internal: a dense cell -> slot map over a grid, reused across calls of one thread.
// A forecast touches only the cells it emits, so clearing only those keeps a 10.5M-cell grid
// cheap after the first call (one allocation per thread and grid size, no per-voxel heap use).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/model/grid.hpp"

namespace occ4d::forecast::detail {

class DenseIndex {
 public:
  /// Borrows the calling thread's map for `n` cells; all entries read 0 (= no slot).
  static DenseIndex& forThread(int slot_id, int64_t n) {
    thread_local DenseIndex maps[2];
    DenseIndex& m = maps[slot_id];
    if (int64_t(m.slot_.size()) < n) {
      m.slot_.assign(size_t(n), 0u);
      m.touched_.reserve(size_t(n) / 8);
    }
    return m;
  }
  [[gnu::always_inline]] uint32_t get(uint32_t cell) const { return slot_[cell]; }
  [[gnu::always_inline]] void set(uint32_t cell, uint32_t slot_plus_one) {
    if (slot_[cell] == 0) touched_.push_back(cell);
    slot_[cell] = slot_plus_one;
  }
  /// Clears every entry set since the last clear.
  void clear() {
    for (uint32_t c : touched_) slot_[c] = 0;
    touched_.clear();
  }

 private:
  std::vector<uint32_t> slot_;
  std::vector<uint32_t> touched_;
};

/// Empties `out` for a forecast of `steps` + 1 steps but keeps its buffers: a caller that reuses
/// one result across calls (the server does) then writes into memory it already owns instead of
/// paying for fresh pages of a multi-megabyte frame on every call.
inline void prepareResult(ForecastResult& out, uint32_t steps) {
  out.frame.sequence = 0;
  out.frame.steps.resize(steps + 1);
  for (uint32_t j = 0; j <= steps; ++j) {
    out.frame.steps[j].j = j;
    out.frame.steps[j].occupancy.voxels.clear();
  }
  out.T_world_ego_future.clear();
  out.instances.clear();
}

/// Clears the map when leaving scope, also on an exception, so the next call finds it clean.
struct ClearOnExit {
  DenseIndex& map;
  ~ClearOnExit() { map.clear(); }
};

/// Maps points of the present ego frame to output cells, with sub-sampling so that a source voxel
/// larger than an output voxel (coarse -> fine) or a rotated one still covers every cell under it.
struct CellMapper {
  const GridSpec& out;
  Eigen::Vector3f inv_size;
  explicit CellMapper(const GridSpec& g) : out(g), inv_size(g.voxel_size.cwiseInverse()) {}

  /// Output cell of p, or false outside the grid.
  [[gnu::always_inline]] bool cellOf(const Eigen::Vector3f& p, uint32_t& cell) const {
    const Eigen::Vector3f r = (p - out.origin).cwiseProduct(inv_size);
    // Truncation is floor for r >= 0; the negated test also rejects NaN.
    if (!(r.x() >= 0.0f && r.y() >= 0.0f && r.z() >= 0.0f)) return false;
    const int ix = int(r.x()), iy = int(r.y()), iz = int(r.z());
    if (ix >= out.dims.x() || iy >= out.dims.y() || iz >= out.dims.z()) return false;
    cell = uint32_t((int64_t(ix) * out.dims.y() + iy) * out.dims.z() + iz);
    return true;
  }

  /// Sub-points per axis for source voxels of size `src`; `rotated` doubles xy (a rotated lattice
  /// maps two centres into one cell here and none there).
  Eigen::Vector3i subdivisions(const Eigen::Vector3f& src, bool rotated) const {
    Eigen::Vector3i n;
    for (int a = 0; a < 3; ++a) {
      const float ratio = src[a] * inv_size[a] * ((rotated && a < 2) ? 2.0f : 1.0f);
      n[a] = std::max(1, int(std::ceil(ratio - 1e-3f)));
    }
    return n;
  }
};

}  // namespace occ4d::forecast::detail
