// Pull resampling of one forecast step onto map keys: every map voxel whose centre falls in a
// reported frame cell takes that cell's report, so rotated or coarser frames leave no holes and
// no map voxel is reported twice. The result is sorted in octree (morton) order for the batched
// single-descent update in LayerTree::applyStep.
//
// Two ways to find the map voxels of a frame cell, with the same answer:
//  - gravity-aligned frames (the ego grid is only yawed, as every driving stack's BEV-aligned
//    occupancy grid is): the z test is separable from x/y, so the x/y candidates are found once
//    per frame column and each voxel of the column only looks up its z range;
//  - any other pose: every key in the rotated cell's bounding box is tested in 3D.

#include <algorithm>
#include <array>

#include "layer_internal.hpp"
#include "parallel.hpp"

namespace occ4d::server {

namespace {

/// Sorts reports by morton code with an LSD radix sort over a compacted code. The keys of one
/// step span a few hundred values per axis, but may straddle a large power-of-two boundary (the
/// world origin is the key-space midpoint, where all 16 bits flip), so sorting on the bits in
/// which the mortons differ could still take 48 bits. Instead, with m such that every axis' key
/// range is shorter than 2^m, each axis' high part k >> m takes at most two values, and
///   code = top << 3m | (morton & (2^{3m} - 1))
/// orders exactly like the morton code when the 3-bit `top` ranks the axes as the morton code
/// would: by the highest bit in which their two high parts differ, z before y before x on ties.
void sortByMorton(std::vector<KeyedReport>& v, std::vector<uint64_t>& order, std::vector<uint64_t>& scratch,
                  std::vector<KeyedReport>& gathered) {
  const size_t n = v.size();
  if (n < 2) return;
  std::array<unsigned, 3> lo{65535, 65535, 65535}, hi{0, 0, 0};
  for (const KeyedReport& r : v)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min<unsigned>(lo[a], r.key[a]);
      hi[a] = std::max<unsigned>(hi[a], r.key[a]);
    }
  int m = 1;
  for (int a = 0; a < 3; ++a)
    while (m < 16 && (hi[a] - lo[a]) >= (1u << m)) ++m;
  constexpr int kIndexBits = 24;
  if (m > 12 || n >= (size_t(1) << kIndexBits)) {  // spans too large to pack: comparison sort
    std::sort(v.begin(), v.end(),
              [](const KeyedReport& x, const KeyedReport& y) { return x.morton < y.morton; });
    return;
  }
  // Rank the axes whose high part takes two values by their first differing bit (ties: z > y > x).
  std::array<int, 3> split_bit{-1, -1, -1};
  for (int a = 0; a < 3; ++a) {
    const unsigned h0 = lo[a] >> m, h1 = hi[a] >> m;
    if (h1 != h0) split_bit[a] = 31 - __builtin_clz(h0 ^ h1);  // h1 == h0 + 1: the carry's top bit
  }
  std::array<int, 3> top_shift{0, 0, 0};
  for (int a = 0; a < 3; ++a) {
    int rank = 0;  // axes that outrank a
    for (int b = 0; b < 3; ++b)
      if (b != a && (split_bit[b] > split_bit[a] || (split_bit[b] == split_bit[a] && b > a))) ++rank;
    top_shift[a] = 2 - rank;
  }
  const uint64_t low_mask = (uint64_t(1) << (3 * m)) - 1;
  order.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const KeyedReport& r = v[i];
    uint64_t top = 0;
    for (int a = 0; a < 3; ++a) top |= uint64_t((r.key[a] >> m) - (lo[a] >> m)) << top_shift[a];
    const uint64_t code = (top << (3 * m)) | (r.morton & low_mask);
    order[i] = (code << kIndexBits) | uint64_t(i);
  }
  const int code_bits = 3 * m + 3;
  constexpr int kDigitBits = 11;  // 2048 buckets: the scatter stays within L1 (14 bits missed it)
  constexpr size_t kBuckets = size_t(1) << kDigitBits;
  scratch.resize(n);
  std::array<uint32_t, kBuckets> start{};
  for (int shift = kIndexBits; shift < kIndexBits + code_bits; shift += kDigitBits) {
    start.fill(0);
    for (uint64_t e : order) ++start[(e >> shift) & (kBuckets - 1)];
    uint32_t sum = 0;
    for (uint32_t& s : start) {
      const uint32_t c = s;
      s = sum;
      sum += c;
    }
    for (uint64_t e : order) scratch[start[(e >> shift) & (kBuckets - 1)]++] = e;
    order.swap(scratch);
  }
  const uint64_t index_mask = (uint64_t(1) << kIndexBits) - 1;
  gathered.resize(n);
  for (size_t i = 0; i < n; ++i) gathered[i] = v[size_t(order[i] & index_mask)];
  v.swap(gathered);
}

/// logit(p) once per distinct value in a row: neighbouring voxels of a forecast often share their
/// probability (quantised network outputs, boxes), and log is the costliest part of a report.
struct LogitMemo {
  float p = -1.0f, value = 0.0f;
  float operator()(float q) {
    if (q != p) {
      p = q;
      value = logit(q);
    }
    return value;
  }
};

void emit(std::vector<KeyedReport>& out, const octomap::OcTreeKey& k, const VoxelReport& v, float logit_p,
          const Eigen::Vector3f& flow_world) {
  out.push_back({mortonOf(k), k, v.cls, v.probability, logit_p, flow_world});
}

using VoxelRange = std::pair<const VoxelReport*, const VoxelReport*>;

/// Any pose: test every key in the bounding box of each rotated frame cell.
void resampleGeneral(VoxelRange voxels, const GridSpec& grid, const Eigen::Isometry3f& T_world_ego,
                     const CellTransform& ct, const LayerTree& keys, std::vector<KeyedReport>& out) {
  const Eigen::Matrix3f R = T_world_ego.linear();
  const Eigen::Vector3f t = T_world_ego.translation();
  const float res = float(keys.getResolution());
  // Shrink by a hair so that an axis-aligned voxel of the map's size yields one candidate.
  const Eigen::Vector3f world_half =
      R.cwiseAbs() * (grid.voxel_size * 0.5f) - Eigen::Vector3f::Constant(1e-4f * res);
  const Eigen::Vector3f step_x = ct.A.col(0) * res, step_y = ct.A.col(1) * res, step_z = ct.A.col(2) * res;
  LogitMemo logit_of;
  for (const VoxelReport* vp = voxels.first; vp != voxels.second; ++vp) {
    const VoxelReport& v = *vp;
    const Eigen::Vector3i cell = grid.cellOfIndex(v.index);
    const Eigen::Vector3f c_world = R * grid.centerOfCell(cell) + t;
    const Eigen::Vector3f lo_w = c_world - world_half, hi_w = c_world + world_half;
    octomap::OcTreeKey lo, hi;
    if (!keys.coordToKeyChecked(octomap::point3d(lo_w.x(), lo_w.y(), lo_w.z()), lo) ||
        !keys.coordToKeyChecked(octomap::point3d(hi_w.x(), hi_w.y(), hi_w.z()), hi))
      continue;  // outside the octree's addressable range
    const Eigen::Vector3f flow_world = R * v.flow;
    const float logit_p = logit_of(v.probability);
    // The candidate's position in cell units is affine in its key: walk it incrementally.
    const Eigen::Vector3f rel0 = ct.A * keys.centerOf(lo) + ct.b;
    for (unsigned kx = lo[0]; kx <= hi[0]; ++kx) {
      const Eigen::Vector3f rx = rel0 + float(kx - lo[0]) * step_x;
      for (unsigned ky = lo[1]; ky <= hi[1]; ++ky) {
        const Eigen::Vector3f rxy = rx + float(ky - lo[1]) * step_y;
        for (unsigned kz = lo[2]; kz <= hi[2]; ++kz) {
          const Eigen::Vector3f rel = rxy + float(kz - lo[2]) * step_z;
          if (GridSpec::floorToInt(rel.x()) != cell.x() || GridSpec::floorToInt(rel.y()) != cell.y() ||
              GridSpec::floorToInt(rel.z()) != cell.z())
            continue;
          emit(out, octomap::OcTreeKey{uint16_t(kx), uint16_t(ky), uint16_t(kz)}, v, logit_p, flow_world);
        }
      }
    }
  }
}

}  // namespace

CellTransform cellTransformOf(const GridSpec& grid, const Eigen::Isometry3f& T_world_ego) {
  const Eigen::Isometry3f T_ego_world = T_world_ego.inverse();
  const Eigen::Vector3f inv_voxel = grid.voxel_size.cwiseInverse();
  return {inv_voxel.asDiagonal() * T_ego_world.linear(),
          inv_voxel.cwiseProduct(T_ego_world.translation() - grid.origin)};
}

bool isGravityAligned(const Eigen::Isometry3f& T_world_ego) {
  const Eigen::Matrix3f& R = T_world_ego.linear();
  return R(2, 0) == 0.0f && R(2, 1) == 0.0f && R(0, 2) == 0.0f && R(1, 2) == 0.0f;
}

FrameResampler::FrameResampler(const GridSpec& grid, const Eigen::Isometry3f& T_world_ego,
                               const LayerTree& keys, const std::vector<const ForecastStep*>& table_steps,
                               int threads)
    : grid_(grid), T_world_ego_(T_world_ego), keys_(keys) {
  const CellTransform ct = cellTransformOf(grid, T_world_ego);
  A_ = ct.A;
  b_ = ct.b;
  // A is the voxel scaling times R's transpose (an isometry's inverse), so R's zeros are A's.
  separable_ = isGravityAligned(T_world_ego);
  if (!separable_) return;
  const Eigen::Matrix3f R = T_world_ego.linear();
  const Eigen::Vector3f t = T_world_ego.translation();
  const int nz = grid.dims.z();

  // z: the map key range of each frame z cell (contiguous, as rel.z is monotone in the key).
  const float z0 = R(2, 2) * grid.origin.z() + t.z();
  const float z1 = R(2, 2) * grid.maxCorner().z() + t.z();
  octomap::key_type lo, hi;
  if (!keys.coordToKeyChecked(std::min(z0, z1), lo) || !keys.coordToKeyChecked(std::max(z0, z1), hi)) {
    separable_ = false;  // the frame leaves the octree's range: the general path skips what is outside
    return;
  }
  kz_of_cell_.assign(size_t(nz), {1, 0});  // empty: lo > hi
  for (unsigned kz = lo; kz <= hi; ++kz) {
    const float rel = A_(2, 2) * float(keys.keyToCoord(octomap::key_type(kz))) + b_.z();
    const int cz = GridSpec::floorToInt(rel);
    if (cz < 0 || cz >= nz) continue;
    auto& r = kz_of_cell_[size_t(cz)];
    if (r.first > r.second) r = {int(kz), int(kz)};
    r.first = std::min(r.first, int(kz));
    r.second = std::max(r.second, int(kz));
  }
  const float hx = 0.5f * grid.voxel_size.x(), hy = 0.5f * grid.voxel_size.y();
  ex_ = std::abs(R(0, 0)) * hx + std::abs(R(0, 1)) * hy;
  ey_ = std::abs(R(1, 0)) * hx + std::abs(R(1, 1)) * hy;

  // The frame columns the steps occupy (voxels of a column are adjacent in index order, so one
  // division per column run); each one's map columns are found once, in parallel.
  if (table_steps.empty()) return;
  const size_t columns = size_t(grid.dims.x()) * size_t(grid.dims.y());
  std::vector<uint8_t> used(columns, 0);
  for (const ForecastStep* s : table_steps) {
    uint64_t run_lo = 0, run_hi = 0;  // voxel indices of the column marked last: [run_lo, run_hi)
    for (const VoxelReport& v : s->occupancy.voxels) {
      if (v.index >= run_lo && v.index < run_hi) continue;
      const uint64_t col = uint64_t(v.index) / uint64_t(nz);
      if (col < columns) used[col] = 1;
      run_lo = col * uint64_t(nz);
      run_hi = run_lo + uint64_t(nz);
    }
  }
  const double res = keys.getResolution();
  slots_ = (int(2.0 * double(ex_) / res) + 2) * (int(2.0 * double(ey_) / res) + 2);
  hit_count_.assign(columns, 0);
  hits_.resize(columns * size_t(slots_));
  auto fill = [&](size_t c0, size_t c1) {
    std::vector<uint32_t> found;
    for (size_t col = c0; col < c1; ++col) {
      if (!used[col]) continue;  // hit_count_ stays 0: no voxel there to resample
      columnHits(int(col / size_t(grid.dims.y())), int(col % size_t(grid.dims.y())), found);
      const size_t n = std::min(found.size(), size_t(slots_));  // the bound holds; min keeps memory safe
      std::copy(found.begin(), found.begin() + long(n), hits_.begin() + long(col * size_t(slots_)));
      hit_count_[col] = uint16_t(n);
    }
  };
  detail::parallelRanges(columns, 1024, threads, fill);
  table_ = true;
}

void FrameResampler::columnHits(int cx, int cy, std::vector<uint32_t>& found) const {
  found.clear();
  const Eigen::Matrix3f R = T_world_ego_.linear();
  const Eigen::Vector3f t = T_world_ego_.translation();
  const float ox = grid_.origin.x() + grid_.voxel_size.x() * (float(cx) + 0.5f);
  const float oy = grid_.origin.y() + grid_.voxel_size.y() * (float(cy) + 0.5f);
  const float wx = R(0, 0) * ox + R(0, 1) * oy + t.x(), wy = R(1, 0) * ox + R(1, 1) * oy + t.y();
  octomap::key_type x0, x1, y0, y1;
  if (!keys_.coordToKeyChecked(wx - ex_, x0) || !keys_.coordToKeyChecked(wx + ex_, x1) ||
      !keys_.coordToKeyChecked(wy - ey_, y0) || !keys_.coordToKeyChecked(wy + ey_, y1))
    return;
  for (unsigned kx = x0; kx <= x1; ++kx) {
    const float px = float(keys_.keyToCoord(octomap::key_type(kx)));
    for (unsigned ky = y0; ky <= y1; ++ky) {
      const float py = float(keys_.keyToCoord(octomap::key_type(ky)));
      // Same sums as A * p + b with p.z's (exactly zero) contributions dropped.
      const float rx = A_(0, 0) * px + A_(0, 1) * py + b_.x();
      const float ry = A_(1, 0) * px + A_(1, 1) * py + b_.y();
      if (GridSpec::floorToInt(rx) == cx && GridSpec::floorToInt(ry) == cy) found.push_back((kx << 16) | ky);
    }
  }
}

void FrameResampler::resample(const ForecastStep& step, std::vector<KeyedReport>& out, size_t first,
                              size_t last) const {
  const auto& all = step.occupancy.voxels;
  last = std::min(last, all.size());
  first = std::min(first, last);
  out.clear();
  out.reserve((last - first) + (last - first) / 4);
  const VoxelRange voxels{all.data() + first, all.data() + last};
  if (!separable_) {
    resampleGeneral(voxels, grid_, T_world_ego_, CellTransform{A_, b_}, keys_, out);
  } else {
    const Eigen::Matrix3f R = T_world_ego_.linear();
    const int nz = grid_.dims.z(), ny = grid_.dims.y();
    std::vector<uint32_t> found;  // the current column's map columns (per-step path)
    const uint32_t* hits = nullptr;
    size_t n_hits = 0;
    int64_t current = -1;
    LogitMemo logit_of;
    for (const VoxelReport* vp = voxels.first; vp != voxels.second; ++vp) {
      const VoxelReport& v = *vp;
      const int64_t col = int64_t(v.index) / nz;
      if (col != current) {
        current = col;
        if (table_) {
          hits = hits_.data() + size_t(col) * size_t(slots_);
          n_hits = hit_count_[size_t(col)];
        } else {
          columnHits(int(col / ny), int(col % ny), found);
          hits = found.data();
          n_hits = found.size();
        }
      }
      if (n_hits == 0) continue;
      const auto [z_lo, z_hi] = kz_of_cell_[size_t(int64_t(v.index) % nz)];
      if (z_lo > z_hi) continue;
      const Eigen::Vector3f flow_world = R * v.flow;
      const float logit_p = logit_of(v.probability);
      for (size_t h = 0; h < n_hits; ++h) {
        const auto kx = octomap::key_type(hits[h] >> 16), ky = octomap::key_type(hits[h] & 0xFFFF);
        for (int kz = z_lo; kz <= z_hi; ++kz)
          emit(out, octomap::OcTreeKey{kx, ky, octomap::key_type(kz)}, v, logit_p, flow_world);
      }
    }
  }
  // Sorting scratch, kept per thread: fusion runs every frame and would otherwise fetch (and
  // page-fault) megabytes of fresh memory each time.
  thread_local std::vector<uint64_t> order, scratch;
  thread_local std::vector<KeyedReport> gathered;
  sortByMorton(out, order, scratch, gathered);
}

void resampleStep(const ForecastStep& step, const GridSpec& grid, const Eigen::Isometry3f& T_world_ego,
                  const LayerTree& keys, std::vector<KeyedReport>& out, size_t first, size_t last) {
  FrameResampler(grid, T_world_ego, keys).resample(step, out, first, last);
}

}  // namespace occ4d::server
