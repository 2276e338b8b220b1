#include "occ4d/model/validation.hpp"

#include <cmath>
#include <sstream>

#include "occ4d/model/classes.hpp"

namespace occ4d {

std::string_view reasonName(RejectReason r) {
  switch (r) {
    case RejectReason::kNone: return "none";
    case RejectReason::kBadGrid: return "bad_grid";
    case RejectReason::kSizeMismatch: return "size_mismatch";
    case RejectReason::kIndexOutOfGrid: return "index_out_of_grid";
    case RejectReason::kNonFinite: return "non_finite";
    case RejectReason::kProbabilityRange: return "probability_out_of_range";
    case RejectReason::kUnknownClass: return "unknown_class";
    case RejectReason::kTimeBackwards: return "time_backwards";
    case RejectReason::kOversized: return "oversized";
    case RejectReason::kBadPose: return "bad_pose";
    case RejectReason::kBadTimeStep: return "bad_time_step";
    case RejectReason::kCount: break;
  }
  return "invalid";
}

Validation validatePose(const Eigen::Isometry3d& T_world_ego) {
  if (!T_world_ego.matrix().allFinite())
    return Validation::fail(RejectReason::kNonFinite, "T_world_ego has a NaN or Inf entry");
  const Eigen::Matrix3d R = T_world_ego.linear();
  const double orth_err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orth_err > 1e-3 || R.determinant() < 0.0) {
    std::ostringstream m;
    m << "T_world_ego rotation is not a rotation (|R^T R - I| = " << orth_err
      << ", det = " << R.determinant() << "); send a unit quaternion";
    return Validation::fail(RejectReason::kBadPose, m.str());
  }
  return {};
}

namespace {

Validation validateOccupancy(const OccupancyGrid& occ, const GridSpec& grid, const std::string& where) {
  const int64_t n = grid.numVoxels();
  if (!std::isfinite(occ.free_probability))
    return Validation::fail(RejectReason::kNonFinite, where + ": free_probability is NaN/Inf");
  if (occ.free_probability < 0.0f || occ.free_probability > 1.0f) {
    std::ostringstream m;
    m << where << ": free_probability " << occ.free_probability << " is outside [0, 1]";
    return Validation::fail(RejectReason::kProbabilityRange, m.str());
  }
  // Observed-cell mask: empty (whole grid covered) or one bit per cell, LSB first.
  if (const size_t mask_bytes = size_t((n + 7) / 8); !occ.observed_mask.empty() && occ.observed_mask.size() != mask_bytes) {
    std::ostringstream m;
    m << where << ": observed_mask has " << occ.observed_mask.size() << " bytes; a grid of " << n
      << " voxels needs " << mask_bytes << " (one bit per voxel, LSB first) or none (whole grid observed)";
    return Validation::fail(RejectReason::kSizeMismatch, m.str());
  }
  for (size_t i = 0; i < occ.voxels.size(); ++i) {
    const VoxelReport& v = occ.voxels[i];
    auto at = [&] {
      std::ostringstream m;
      m << where << " voxel " << i << " (index " << v.index << "): ";
      return m.str();
    };
    if (int64_t(v.index) >= n) {
      std::ostringstream m;
      m << at() << "index is outside the grid of " << n << " voxels (" << grid.dims.x() << "x"
        << grid.dims.y() << "x" << grid.dims.z() << ")";
      return Validation::fail(RejectReason::kIndexOutOfGrid, m.str());
    }
    if (!std::isfinite(v.probability) || !v.flow.allFinite())
      return Validation::fail(RejectReason::kNonFinite, at() + "probability or flow is NaN/Inf");
    if (v.probability < 0.0f || v.probability > 1.0f) {
      std::ostringstream m;
      m << at() << "probability " << v.probability << " is outside [0, 1]";
      return Validation::fail(RejectReason::kProbabilityRange, m.str());
    }
    if (v.cls == 0 || !isKnownClass(v.cls)) {
      std::ostringstream m;
      m << at() << "class " << int(v.cls)
        << (v.cls == 0 ? " (free) must not be listed; covered voxels that are not listed are free"
                       : " is not a nuScenes-Occupancy class (1..16)");
      return Validation::fail(RejectReason::kUnknownClass, m.str());
    }
  }
  return {};
}

Validation validateGridAndPose(const GridSpec& grid, const Eigen::Isometry3d& T, double stamp) {
  std::string why;
  if (!grid.isValid(&why)) return Validation::fail(RejectReason::kBadGrid, why);
  if (!std::isfinite(stamp)) return Validation::fail(RejectReason::kNonFinite, "stamp is NaN/Inf");
  return validatePose(T);
}

}  // namespace

Validation validateFrame(const ForecastFrame& frame, const FrameLimits& limits) {
  if (auto v = validateGridAndPose(frame.grid, frame.T_world_ego, frame.stamp); !v.ok()) return v;
  if (!std::isfinite(frame.dt)) return Validation::fail(RejectReason::kNonFinite, "dt is NaN/Inf");
  if (frame.dt <= 0.0) return Validation::fail(RejectReason::kBadTimeStep, "dt must be > 0 s");
  if (frame.steps.empty())
    return Validation::fail(RejectReason::kSizeMismatch, "frame has no steps; send j = 0..f");
  if (frame.steps.size() > limits.max_steps) {
    std::ostringstream m;
    m << "frame has " << frame.steps.size() << " steps; the server accepts at most " << limits.max_steps;
    return Validation::fail(RejectReason::kOversized, m.str());
  }
  size_t total = 0;
  for (size_t s = 0; s < frame.steps.size(); ++s) {
    const ForecastStep& step = frame.steps[s];
    if (step.j != s) {
      std::ostringstream m;
      m << "step " << s << " says j = " << step.j << "; steps must be j = 0..f in order";
      return Validation::fail(RejectReason::kSizeMismatch, m.str());
    }
    if (step.occupancy.voxels.size() > limits.max_voxels_per_step) {
      std::ostringstream m;
      m << "step " << s << " lists " << step.occupancy.voxels.size()
        << " voxels; the server accepts at most " << limits.max_voxels_per_step << " per step";
      return Validation::fail(RejectReason::kOversized, m.str());
    }
    if (int64_t(step.occupancy.voxels.size()) > frame.grid.numVoxels()) {
      std::ostringstream m;
      m << "step " << s << " lists " << step.occupancy.voxels.size() << " voxels but the grid has only "
        << frame.grid.numVoxels();
      return Validation::fail(RejectReason::kSizeMismatch, m.str());
    }
    total += step.occupancy.voxels.size();
  }
  if (total > limits.max_total_voxels) {
    std::ostringstream m;
    m << "frame lists " << total << " voxels in all; the server accepts at most " << limits.max_total_voxels;
    return Validation::fail(RejectReason::kOversized, m.str());
  }
  for (size_t s = 0; s < frame.steps.size(); ++s)
    if (auto v = validateOccupancy(frame.steps[s].occupancy, frame.grid, "step " + std::to_string(s)); !v.ok())
      return v;
  return {};
}

Validation validateObserved(const ObservedFrame& frame, const FrameLimits& limits) {
  if (auto v = validateGridAndPose(frame.grid, frame.T_world_ego, frame.stamp); !v.ok()) return v;
  if (frame.occupancy.voxels.size() > limits.max_voxels_per_step) {
    std::ostringstream m;
    m << "observation lists " << frame.occupancy.voxels.size() << " voxels; the server accepts at most "
      << limits.max_voxels_per_step;
    return Validation::fail(RejectReason::kOversized, m.str());
  }
  return validateOccupancy(frame.occupancy, frame.grid, "observation");
}

}  // namespace occ4d
