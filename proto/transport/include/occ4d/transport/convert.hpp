#pragma once
// Conversions between model structs and DDS samples. Outgoing samples borrow their buffers from
// a holder object (no copies into DDS-owned memory); incoming samples are copied into model
// structs so the DDS loan can be returned at once.

#include <string>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d_common.h"
#include "occ4d_frames.h"

namespace occ4d::transport {

occ4d_msgs_Pose toMsg(const Eigen::Isometry3d& T);
/// The rotation of a quaternion of norm n is scaled by n^2 (not normalised), so validation
/// refuses a non-unit quaternion by name; a zero or non-finite one gives a non-finite matrix,
/// which validation also rejects with a reason.
Eigen::Isometry3d toModel(const occ4d_msgs_Pose& p);
occ4d_msgs_GridSpec toMsg(const GridSpec& g);
GridSpec toModel(const occ4d_msgs_GridSpec& g);

/// An outgoing ForecastFrame sample and the storage it points into.
class ForecastFrameSample {
 public:
  explicit ForecastFrameSample(const ForecastFrame& frame);
  ForecastFrameSample(const ForecastFrameSample&) = delete;
  ForecastFrameSample& operator=(const ForecastFrameSample&) = delete;
  const occ4d_msgs_ForecastFrame* sample() const { return &msg_; }

 private:
  std::string source_;
  std::vector<std::vector<occ4d_msgs_Voxel>> voxels_;
  std::vector<std::vector<uint8_t>> masks_;
  std::vector<occ4d_msgs_ForecastStep> steps_;
  occ4d_msgs_ForecastFrame msg_{};
};

class ObservationFrameSample {
 public:
  ObservationFrameSample(const ObservedFrame& frame, const std::string& source_id, uint64_t seq);
  ObservationFrameSample(const ObservationFrameSample&) = delete;
  ObservationFrameSample& operator=(const ObservationFrameSample&) = delete;
  const occ4d_msgs_ObservationFrame* sample() const { return &msg_; }

 private:
  std::string source_;
  std::vector<occ4d_msgs_Voxel> voxels_;
  std::vector<uint8_t> mask_;
  occ4d_msgs_ObservationFrame msg_{};
};

ForecastFrame toModel(const occ4d_msgs_ForecastFrame& msg);
/// The same into `*into`, whose vectors keep their capacity: a receiver that converts frame after
/// frame into one ForecastFrame allocates (and page-faults) its voxel arrays once, not per frame.
void toModel(const occ4d_msgs_ForecastFrame& msg, ForecastFrame* into);
ObservedFrame toModel(const occ4d_msgs_ObservationFrame& msg, std::string* source_id, uint64_t* seq);

/// Serialized (CDR) bytes of the largest forecast or observation frame `limits` let through:
/// every step at its largest mask, the voxels of the whole frame, the longest source id. The
/// server sets Cyclone's MaxSampleSize from it (with its largest reply), so that a larger sample
/// is dropped by Cyclone before it is reassembled instead of held whole and then refused.
uint64_t largestFrameSampleBytes(const FrameLimits& limits);

}  // namespace occ4d::transport
