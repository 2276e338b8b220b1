#pragma once
// Pull resampling of a forecast step onto map keys (the first half of fast fusion): every map
// voxel whose centre falls in a reported frame cell takes that cell's report, so rotated or
// coarser frames leave no holes and no map voxel is reported twice.

#include <Eigen/Geometry>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d/server/layer_tree.hpp"

namespace occ4d::server {

/// True when the ego frame's z axis is the world's (the rotation is a yaw only, exactly); such
/// frames take the faster separable path.
bool isGravityAligned(const Eigen::Isometry3f& T_world_ego);

/// World -> frame-cell-unit transform: rel = A * p_world + b, and the frame cell of a map voxel
/// is floor(rel): the cell frameCellOfMapCenter defines, computed without divisions (the two can
/// differ by float rounding on a cell face). Resampling and the layers' coverage tests both use
/// this one, so that they agree to the bit on which cell a map voxel is in.
struct CellTransform {
  Eigen::Matrix3f A;
  Eigen::Vector3f b;
};
CellTransform cellTransformOf(const GridSpec& grid, const Eigen::Isometry3f& T_world_ego);

/// Resamples the steps of one frame, which share its pose and grid. Gravity-aligned frames use
/// the separable path: the map columns (kx, ky) of each frame column the steps occupy are found
/// once for the whole frame (in parallel over `threads`), since a frame's steps mostly cover the
/// same columns (ground, buildings, objects that moved a little), and put in the octree's order
/// once; each step's voxels are indexed by frame column once. A step's reports then come out
/// column by column in that order, with no per-report sort. Other poses test every key of each
/// rotated cell's bounding box and sort the reports by morton code.
/// resample() is const and may run on several threads at once.
class FrameResampler {
 public:
  FrameResampler(const GridSpec& grid, const Eigen::Isometry3f& T_world_ego, const LayerTree& keys,
                 std::vector<const ForecastStep*> steps, int threads = 1);
  /// Part `part` of `parts` of step `si`'s reports (flow rotated to the world): every map voxel
  /// whose centre is in a reported cell, once. The parts have disjoint keys and together are the
  /// step's reports, so they can be prepared in parallel and applied one after the other. Order,
  /// for the tree update's locality (LayerTree::applyStep takes any order): separable path, by
  /// blocks of 2^kBlockBits x 2^kBlockBits map columns in morton order, within a block by kz,
  /// within a kz by column in morton order (so each subtree of 2^kBlockBits leaves a side comes
  /// in one stretch); general path, morton order. `out` is overwritten (its capacity reused).
  void resample(size_t si, std::vector<KeyedReport>& out, size_t part = 0, size_t parts = 1) const;
  static constexpr unsigned kBlockBits = 3;
  size_t steps() const { return steps_.size(); }
  bool separable() const { return separable_; }

 private:
  void columnHits(int cx, int cy, std::vector<uint32_t>& found) const;
  void resampleColumns(size_t si, std::vector<KeyedReport>& out, size_t part, size_t parts) const;

  GridSpec grid_;
  Eigen::Isometry3f T_world_ego_;
  const LayerTree& keys_;
  std::vector<const ForecastStep*> steps_;
  Eigen::Matrix3f A_;  ///< world -> frame cell units: rel = A p + b
  Eigen::Vector3f b_;
  bool separable_ = false;
  float ex_ = 0.0f, ey_ = 0.0f;                  ///< half extent of a rotated frame column (m)
  std::vector<std::pair<int, int>> kz_of_cell_;  ///< map key range of each frame z cell
  int kz_first_ = 0;                             ///< spread_z_[kz - kz_first_]: kz's morton bits
  std::vector<uint64_t> spread_z_;
  /// Every map column of every occupied frame column, in morton order of (kx, ky):
  /// kx << 48 | ky << 32 | frame column.
  std::vector<uint64_t> map_columns_;
  /// Per step, its voxels by frame column: voxels_of_column_[si][column_start_[si][c] ..
  /// column_start_[si][c + 1]) are the positions in the step's voxel list of column c's voxels.
  std::vector<std::vector<uint32_t>> column_start_;
  std::vector<std::vector<uint32_t>> voxels_of_column_;
};

/// One step's occupied voxels pulled onto map keys (flow rotated to the world), sorted by morton
/// code: the reports FrameResampler gives, in one canonical order (for tests and one-off use).
/// The frame cell of a map voxel is the one frameCellOfMapCenter names. `keys` supplies the map's
/// key arithmetic only. `out` is overwritten.
void resampleStep(const ForecastStep& step, const GridSpec& grid, const Eigen::Isometry3f& T_world_ego,
                  const LayerTree& keys, std::vector<KeyedReport>& out);

}  // namespace occ4d::server
