#pragma once
// Flow forecasting metric VPQ_f (Drive-OccWorld appendix, eq. 4; Cam4DOcc's public code):
//  1. instance centres: 3D non-maximum suppression on the present movable probability
//     (threshold 0.1, kernel 7), nearby centres merged, at most 100;
//  2. present voxels grouped by their backward centripetal flow to the nearest centre;
//  3. ids propagated to each future frame along that frame's flow (a voxel takes the id found
//     at voxel + flow in the previous frame);
//  4. per frame, a predicted instance matches a ground-truth one when IoU > 0.2 and the pairing
//     agrees with the one made earlier for that ground-truth id (else: id switch = FP + FN);
//  5. VPQ of a sample = sum IoU(TP) / (TP + FP/2 + FN/2) over its frames t = 0..f;
//     VPQ_f = mean over samples.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "occ4d/model/grid.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d::metrics {

/// One predicted movable voxel of one frame.
struct MovableVoxel {
  uint32_t index = 0;
  float probability = 1.0f;                        ///< P(movable); 1 for hard labels
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();  ///< backward centripetal flow (m)
};
/// Ground-truth instance voxel of one frame.
struct InstanceVoxel {
  uint32_t index = 0;
  uint32_t id = 0;  ///< > 0, consistent over the frames of a sample
};

struct VpqParams {
  float centre_threshold = 0.1f;  ///< NMS keeps voxels with probability >= this
  int nms_kernel = 7;             ///< cube edge (voxels), odd
  int max_centres = 100;
  /// Centres closer than this (m) are averaged (the paper's "center clustering").
  float merge_distance = 2.0f;
  float iou_threshold = 0.2f;  ///< a match needs IoU strictly greater than this
  Status isValid() const;
};

/// Centres (m, grid frame) of the present frame. Candidates are the voxels that are the maximum of
/// their kernel. A flat plateau (hard 0/1 labels) makes every voxel of a blob a candidate, so
/// 26-connected candidates are first reduced to their centroid; on a soft probability map the
/// candidates are isolated and this step does nothing. Then each centre is replaced by the mean of
/// the centres within merge_distance (as Cam4DOcc's find_instance_centers), duplicates dropped,
/// and the strongest max_centres kept.
std::vector<Eigen::Vector3f> findInstanceCentres(const GridSpec& grid,
                                                 const std::vector<MovableVoxel>& present,
                                                 const VpqParams& params);

/// Instance ids (1-based, 0 = none) per frame, aligned with `frames[t]`; frames[0] is the present.
std::vector<std::vector<uint32_t>> predictInstances(const GridSpec& grid,
                                                    const std::vector<std::vector<MovableVoxel>>& frames,
                                                    const VpqParams& params);

struct PanopticCounts {
  double iou_sum = 0.0;
  int tp = 0;
  int fp = 0;
  int fn = 0;
  double denominator() const { return tp + 0.5 * fp + 0.5 * fn; }
  PanopticCounts& operator+=(const PanopticCounts& o) {
    iou_sum += o.iou_sum;
    tp += o.tp;
    fp += o.fp;
    fn += o.fn;
    return *this;
  }
};

/// Matches one frame. Both lists sorted by index; `pred_ids` aligned with `pred` (0 = no instance).
/// `id_mapping` (gt id -> pred id) carries the pairing over the frames of one sample.
/// Pairs with IoU > threshold are taken greedily by falling IoU, one-to-one (with a threshold of 0.5
/// as in FIERY they are unique anyway; at 0.2 they need not be).
PanopticCounts matchFrame(const std::vector<InstanceVoxel>& gt, const std::vector<MovableVoxel>& pred,
                          const std::vector<uint32_t>& pred_ids, std::map<uint32_t, uint32_t>& id_mapping,
                          float iou_threshold);

/// Accumulates VPQ over samples.
class VpqAccumulator {
 public:
  explicit VpqAccumulator(VpqParams params = {}) : params_(params) {}
  /// gt[t] and pred[t] for t = 0..f (same length). Returns this sample's counts.
  PanopticCounts addSample(const GridSpec& grid, const std::vector<std::vector<InstanceVoxel>>& gt,
                           const std::vector<std::vector<MovableVoxel>>& pred);
  /// Mean over samples whose denominator is > 0 (a sample with no instance in either has no VPQ);
  /// NaN if there is none.
  double vpq() const;
  int samplesScored() const { return scored_; }
  int samplesSkipped() const { return skipped_; }
  const PanopticCounts& totals() const { return totals_; }

 private:
  VpqParams params_;
  double sum_ = 0.0;
  int scored_ = 0;
  int skipped_ = 0;
  PanopticCounts totals_;
};

}  // namespace occ4d::metrics
