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
/// the separable path: the map columns (kx, ky) of a frame column are found once per column -
/// for the columns that `table_steps` occupy, once for the whole frame before any step (in
/// parallel over `threads`), since a frame's steps mostly cover the same columns (ground,
/// buildings, objects that moved a little); per step and column otherwise.
/// resample() is const and may run on several threads at once.
class FrameResampler {
 public:
  FrameResampler(const GridSpec& grid, const Eigen::Isometry3f& T_world_ego, const LayerTree& keys,
                 const std::vector<const ForecastStep*>& table_steps = {}, int threads = 1);
  /// Voxels [first, last) of `step` (see resampleStep).
  void resample(const ForecastStep& step, std::vector<KeyedReport>& out, size_t first = 0,
                size_t last = size_t(-1)) const;

 private:
  void columnHits(int cx, int cy, std::vector<uint32_t>& found) const;

  GridSpec grid_;
  Eigen::Isometry3f T_world_ego_;
  const LayerTree& keys_;
  Eigen::Matrix3f A_;  ///< world -> frame cell units: rel = A p + b
  Eigen::Vector3f b_;
  bool separable_ = false;
  float ex_ = 0.0f, ey_ = 0.0f;                  ///< half extent of a rotated frame column (m)
  std::vector<std::pair<int, int>> kz_of_cell_;  ///< map key range of each frame z cell
  bool table_ = false;                           ///< the used columns' map columns, precomputed
  int slots_ = 0;
  std::vector<uint16_t> hit_count_;
  std::vector<uint32_t> hits_;  ///< kx << 16 | ky, slots_ per frame column
};

/// One step's occupied voxels pulled onto map keys (flow rotated to the world), sorted by morton
/// code. The frame cell of a map voxel is the one frameCellOfMapCenter names. `keys` supplies the
/// map's key arithmetic only. `out` is overwritten (its capacity reused). Only the step's voxels
/// [first, last) are resampled (all by default), so that parts of a step can be prepared in
/// parallel; their outputs have disjoint keys.
void resampleStep(const ForecastStep& step, const GridSpec& grid, const Eigen::Isometry3f& T_world_ego,
                  const LayerTree& keys, std::vector<KeyedReport>& out, size_t first = 0,
                  size_t last = size_t(-1));

}  // namespace occ4d::server
