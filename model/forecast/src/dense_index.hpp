#pragma once
// Internal: a dense cell -> slot map over a grid, reused across calls of one thread.
// A forecast touches only the cells it emits, so clearing only those keeps a 10.5M-cell grid
// cheap after the first call (one allocation per thread and grid size, no per-voxel heap use).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <vector>

#include "occ4d/model/grid.hpp"

namespace occ4d::forecast::detail {

class DenseIndex {
 public:
  /// Borrows the calling thread's map for `n` cells; all entries read 0 (= no slot).
  static DenseIndex& forThread(int slot_id, int64_t n) {
    thread_local DenseIndex maps[2];
    DenseIndex& m = maps[slot_id];
    if (int64_t(m.slot_.size()) < n) m.slot_.assign(size_t(n), 0u);
    return m;
  }
  uint32_t get(uint32_t cell) const { return slot_[cell]; }
  void set(uint32_t cell, uint32_t slot_plus_one) {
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
  bool cellOf(const Eigen::Vector3f& p, uint32_t& cell) const {
    const Eigen::Vector3f r = (p - out.origin).cwiseProduct(inv_size);
    const int ix = int(std::floor(r.x())), iy = int(std::floor(r.y())), iz = int(std::floor(r.z()));
    if (ix < 0 || iy < 0 || iz < 0 || ix >= out.dims.x() || iy >= out.dims.y() || iz >= out.dims.z())
      return false;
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
