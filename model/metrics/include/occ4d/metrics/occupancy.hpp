#pragma once
// Occupancy forecasting metrics of Drive-OccWorld (appendix "Metrics", eqs. 1-3), computed the way
// Cam4DOcc's public code does: confusion matrices are summed over frames and over the whole set
// first, and IoU is taken from the sums (not averaged per sample).
//
// Frames are sparse: a sorted list of (linear index, label) of the occupied voxels; every voxel of
// the grid that is not listed is free (label 0). The free-free cell of a matrix is filled from the
// grid's voxel count, so a frame costs O(occupied voxels), not O(grid).

#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"

namespace occ4d::metrics {

/// One occupied voxel: linear index in the frame's GridSpec and its label (> 0).
struct LabelledVoxel {
  uint32_t index = 0;
  uint8_t label = 0;
  bool operator<(const LabelledVoxel& o) const { return index < o.index; }
};
using SparseLabels = std::vector<LabelledVoxel>;  ///< sorted by index, unique

/// n x n counts, row = ground truth, column = prediction; class 0 is free.
class ConfusionMatrix {
 public:
  explicit ConfusionMatrix(int num_classes = 2);

  int numClasses() const { return n_; }
  uint64_t at(int gt, int pred) const { return counts_[size_t(gt) * size_t(n_) + size_t(pred)]; }
  void add(int gt, int pred, uint64_t count = 1) { counts_[size_t(gt) * size_t(n_) + size_t(pred)] += count; }
  ConfusionMatrix& operator+=(const ConfusionMatrix& o);
  uint64_t total() const;

  /// IoU_c = TP / (TP + FP + FN) (eq. 1 per class). NaN when the class is absent from both.
  double iou(int cls) const;
  /// Mean IoU over classes 1..n-1 ("all classes but free"), skipping classes absent from both
  /// (NaN if every class is absent).
  double meanIoU() const;
  /// Collapses classes through `mapping` (old class -> new class, size n) into `num_out` classes.
  /// Exact, because the mapping is applied to both the ground-truth and the predicted label.
  ConfusionMatrix remapped(const std::vector<int>& mapping, int num_out) const;

  const std::vector<uint64_t>& counts() const { return counts_; }

 private:
  int n_;
  std::vector<uint64_t> counts_;
};

/// Adds one frame: `gt` and `pred` sorted by index; labels >= matrix size are an error (why not).
/// `num_voxels` is the grid's voxel count (for the free-free cell).
Status accumulateFrame(ConfusionMatrix& cm, const SparseLabels& gt, const SparseLabels& pred,
                       int64_t num_voxels);

/// Label maps for the paper's tasks (over the 17 nuScenes-Occupancy classes).
/// 17 -> {0 free, 1 GMO, 2 GSO}: Table 2 "Fine-grained GMO and GSO"; its GMO IoU is also
/// Table 1 "Fine-grained GMO".
std::vector<int> gmoGsoMapping();
/// 17 -> {0 free, 1 GMO}: the inflated (box-filled) GMO task of Table 1.
std::vector<int> gmoBinaryMapping();

/// Per-timestep confusion matrices of a forecasting set: step 0 is the present, 1..f the future.
class ForecastConfusion {
 public:
  ForecastConfusion(int num_classes, int num_steps);  ///< num_steps = f + 1

  int numSteps() const { return int(steps_.size()); }
  int numClasses() const { return steps_.empty() ? 0 : steps_[0].numClasses(); }
  Status add(int step, const SparseLabels& gt, const SparseLabels& pred, int64_t num_voxels);
  const ConfusionMatrix& step(int j) const { return steps_.at(size_t(j)); }
  /// Steps 1..last pooled into one matrix (docs/DESIGN.md: "mIoU_f: future frames pooled").
  ConfusionMatrix pooledFuture(int last) const;
  ForecastConfusion remapped(const std::vector<int>& mapping, int num_out) const;
  ForecastConfusion& operator+=(const ForecastConfusion& o);

 private:
  std::vector<ConfusionMatrix> steps_;
};

/// The numbers of one task at a horizon of `future_steps` steps.
struct OccupancyScores {
  /// IoU per class (index = class) at the present (mIoU_c, eq. 1) and over future steps pooled.
  std::vector<double> iou_present;
  std::vector<double> iou_future;
  std::vector<double> iou_weighted;   ///< eq. 3 per class
  double miou_present = 0.0;          ///< mIoU_c
  double miou_future = 0.0;           ///< mIoU_f
  double miou_future_weighted = 0.0;  ///< weighted mIoU_f (eq. 3)
  std::vector<double> miou_per_step;  ///< mIoU at each step 0..future_steps
};

/// Scores over steps 0..future_steps. Weighted mIoU_f, eq. 3:
///   (1/N_f) sum_{t=1..N_f} (1/t) sum_{k=1..t} IoU_k,
/// with IoU_k from the set-summed matrix of step k.
OccupancyScores scoreForecast(const ForecastConfusion& fc, int future_steps);

}  // namespace occ4d::metrics
