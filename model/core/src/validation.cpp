#include "occ4d/model/validation.hpp"

#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "occ4d/model/classes.hpp"
#include "occ4d/model/planning_defaults.hpp"

namespace occ4d {

Status CostWeights::isValid() const {
  std::string why;
  for (const auto& [name, field] : kCostWeightNames)
    if (!(std::isfinite(this->*field) && this->*field >= 0.0))
      why += (why.empty() ? "weight " : "; weight ") + std::string(name) + " must be finite and >= 0";
  return why.empty() ? Status::success() : Status::error(why);
}

std::string_view reasonName(RejectReason r) {
  switch (r) {
    case RejectReason::kNone:
      return "none";
    case RejectReason::kBadGrid:
      return "bad_grid";
    case RejectReason::kSizeMismatch:
      return "size_mismatch";
    case RejectReason::kIndexOutOfGrid:
      return "index_out_of_grid";
    case RejectReason::kNonFinite:
      return "non_finite";
    case RejectReason::kProbabilityRange:
      return "probability_out_of_range";
    case RejectReason::kUnknownClass:
      return "unknown_class";
    case RejectReason::kTimeBackwards:
      return "time_backwards";
    case RejectReason::kOversized:
      return "oversized";
    case RejectReason::kBadPose:
      return "bad_pose";
    case RejectReason::kBadTimeStep:
      return "bad_time_step";
    case RejectReason::kDuplicateVoxel:
      return "duplicate_voxel";
    case RejectReason::kStampOutOfRange:
      return "stamp_out_of_range";
    case RejectReason::kStampTooFarAhead:
      return "stamp_too_far_ahead";
    case RejectReason::kStale:
      return "stale";
    case RejectReason::kBadSourceId:
      return "bad_source_id";
    case RejectReason::kInternalError:
      return "internal_error";
    case RejectReason::kDropped:
      return "dropped";
    case RejectReason::kFlowOutOfRange:
      return "flow_out_of_range";
    case RejectReason::kCount:
      break;
  }
  return "invalid";
}

std::string printableId(std::string_view id, const PrintableIdStyle& style) {
  std::string out;
  const size_t n = std::min(id.size(), style.max_bytes);
  for (size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(id[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\' &&
        (style.quote == '\0' || c != static_cast<unsigned char>(style.quote))) {
      out += char(c);
    } else {
      static const char* hex = "0123456789abcdef";
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    }
  }
  if (id.size() > style.max_bytes)
    out += style.cut_with_size ? "...(" + std::to_string(id.size()) + " bytes)" : std::string("...");
  return out;
}

Validation validatePose(const Eigen::Isometry3d& T_world_ego, const FrameLimits& limits) {
  if (!T_world_ego.matrix().allFinite())
    return Validation::fail(RejectReason::kNonFinite, "T_world_ego has a NaN or Inf entry");
  const Eigen::Matrix3d R = T_world_ego.linear();
  const Eigen::Matrix3d RtR = R.transpose() * R;
  const double orth_err = (RtR - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orth_err > 1e-3 || R.determinant() < 0.0) {
    std::ostringstream m;
    // The DDS conversion keeps a non-unit quaternion's |q|^2 as a uniform scale of R, so that it
    // is named here instead of being normalised away.
    const double scale = RtR.trace() / 3.0;
    if ((RtR - scale * Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-3 * std::max(1.0, scale) &&
        R.determinant() > 0.0)
      m << "T_world_ego quaternion has norm " << std::sqrt(std::sqrt(scale))
        << ", not 1; send a unit quaternion";
    else
      m << "T_world_ego rotation is not a rotation (|R^T R - I| = " << orth_err
        << ", det = " << R.determinant() << "); send a unit quaternion";
    return Validation::fail(RejectReason::kBadPose, m.str());
  }
  const double d = T_world_ego.translation().cwiseAbs().maxCoeff();
  if (d > limits.max_abs_position) {
    std::ostringstream m;
    m << "T_world_ego position (" << T_world_ego.translation().transpose() << ") is more than "
      << limits.max_abs_position << " m from the world origin, outside what the map can store";
    return Validation::fail(RejectReason::kBadPose, m.str());
  }
  return {};
}

Validation validateGrid(const GridSpec& grid, const FrameLimits& limits) {
  if (Status st = grid.isValid(); !st.ok())
    return Validation::fail(RejectReason::kBadGrid, std::move(st.message));
  std::ostringstream m;
  m << "grid " << grid.dims.x() << "x" << grid.dims.y() << "x" << grid.dims.z() << ": ";
  if (grid.dims.maxCoeff() > limits.max_grid_dim) {
    m << "a dimension exceeds " << limits.max_grid_dim << " cells";
  } else if (grid.numVoxels() > limits.max_grid_cells) {
    m << grid.numVoxels() << " cells, more than the " << limits.max_grid_cells << " the server accepts";
  } else if (int64_t(grid.dims.x()) * grid.dims.y() > limits.max_grid_columns) {
    m << int64_t(grid.dims.x()) * grid.dims.y() << " columns (nx * ny), more than the "
      << limits.max_grid_columns << " the server accepts";
  } else if (grid.voxel_size.minCoeff() < limits.min_voxel_size) {
    m << "voxel edge " << grid.voxel_size.minCoeff() << " m is below " << limits.min_voxel_size << " m";
  } else if (limits.map_resolution > 0 &&
             // (1 + 1e-6): a float edge of exactly 4 map voxels (0.8f for 0.2) is not above it
             double(grid.voxel_size.maxCoeff()) >
                 limits.max_voxel_to_map_ratio * limits.map_resolution * (1.0 + 1e-6)) {
    m << "voxel edge " << grid.voxel_size.maxCoeff() << " m is more than " << limits.max_voxel_to_map_ratio
      << " map voxels (" << limits.max_voxel_to_map_ratio * limits.map_resolution
      << " m at the map resolution " << limits.map_resolution << " m)";
  } else if (grid.origin.cast<double>().cwiseAbs().maxCoeff() > limits.max_abs_position) {
    m << "origin is more than " << limits.max_abs_position << " m from the ego";
  } else {
    return {};
  }
  return Validation::fail(RejectReason::kBadGrid, m.str());
}

Validation validateSourceId(std::string_view source_id, const FrameLimits& limits) {
  if (source_id.size() <= limits.max_source_id_bytes) return {};
  return Validation::fail(RejectReason::kBadSourceId,
                          "source id of " + std::to_string(source_id.size()) + " bytes is longer than the " +
                              std::to_string(limits.max_source_id_bytes) + " allowed");
}

FrameLimits FrameLimits::forProducers() {
  FrameLimits l;
  l.max_steps = std::numeric_limits<size_t>::max();
  l.max_voxels_per_step = std::numeric_limits<size_t>::max();
  l.max_total_voxels = std::numeric_limits<size_t>::max();
  l.map_resolution = 0.0;  // the ratio check is off; max_map_reports still bounds the frame
  return l;
}

std::string classLabelProblem(int64_t cls) {
  if (cls != 0 && cls >= 0 && cls <= std::numeric_limits<int>::max() && isKnownClass(int(cls))) return {};
  std::ostringstream m;
  m << "class " << cls
    << (cls == 0 ? " (free) must not be listed; covered voxels that are not listed are free"
                 : " is not a nuScenes-Occupancy class (1..16)");
  return m.str();
}

namespace {

/// Map voxel reports one listed voxel can turn into (per axis, map voxel centres in the cell).
uint64_t mapReportsPerVoxel(const GridSpec& grid, double map_resolution) {
  if (!(map_resolution > 0)) return 1;
  uint64_t n = 1;
  for (int a = 0; a < 3; ++a)
    n *= uint64_t(std::max(1.0, std::ceil(double(grid.voxel_size[a]) / map_resolution - 1e-3)));
  return n;
}

/// One bit per grid cell, reused step after step (set while a step is checked, cleared after).
class CellMarks {
 public:
  explicit CellMarks(int64_t cells) : bits_(size_t((cells + 63) / 64), 0) {}
  /// False when `index` was marked already.
  bool mark(uint32_t index) {
    uint64_t& w = bits_[index >> 6];
    const uint64_t bit = uint64_t(1) << (index & 63);
    if (w & bit) return false;
    w |= bit;
    return true;
  }
  void clear(const std::vector<VoxelReport>& voxels, size_t n) {
    for (size_t i = 0; i < n; ++i) bits_[voxels[i].index >> 6] = 0;
  }

 private:
  std::vector<uint64_t> bits_;
};

Validation validateOccupancy(const OccupancyGrid& occ, const GridSpec& grid, const std::string& where,
                             CellMarks& marks, const FrameLimits& limits) {
  const int64_t n = grid.numVoxels();
  if (!std::isfinite(occ.free_probability))
    return Validation::fail(RejectReason::kNonFinite, where + ": free_probability is NaN/Inf");
  if (occ.free_probability < 0.0f || occ.free_probability > 1.0f) {
    std::ostringstream m;
    m << where << ": free_probability " << occ.free_probability << " is outside [0, 1]";
    return Validation::fail(RejectReason::kProbabilityRange, m.str());
  }
  // Observed-cell mask: empty (whole grid covered) or one bit per cell, LSB first.
  if (const size_t mask_bytes = size_t((n + 7) / 8);
      !occ.observed_mask.empty() && occ.observed_mask.size() != mask_bytes) {
    std::ostringstream m;
    m << where << ": observed_mask has " << occ.observed_mask.size() << " bytes; a grid of " << n
      << " voxels needs " << mask_bytes << " (one bit per voxel, LSB first) or none (whole grid observed)";
    return Validation::fail(RejectReason::kSizeMismatch, m.str());
  }
  Validation result;
  size_t i = 0;
  for (; i < occ.voxels.size(); ++i) {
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
      result = Validation::fail(RejectReason::kIndexOutOfGrid, m.str());
      break;
    }
    if (!marks.mark(v.index)) {
      result = Validation::fail(RejectReason::kDuplicateVoxel,
                                at() + "the cell is listed more than once; list each occupied cell once");
      break;
    }
    if (!std::isfinite(v.probability) || !v.flow.allFinite()) {
      result = Validation::fail(RejectReason::kNonFinite, at() + "probability or flow is NaN/Inf");
      break;
    }
    if (v.flow.cwiseAbs().maxCoeff() > limits.max_abs_flow) {
      std::ostringstream m;
      m << at() << "flow (" << v.flow.x() << ", " << v.flow.y() << ", " << v.flow.z()
        << ") m has a component past +-" << limits.max_abs_flow << " m (flow is one step's displacement)";
      result = Validation::fail(RejectReason::kFlowOutOfRange, m.str());
      break;
    }
    if (v.probability < 0.0f || v.probability > 1.0f) {
      std::ostringstream m;
      m << at() << "probability " << v.probability << " is outside [0, 1]";
      result = Validation::fail(RejectReason::kProbabilityRange, m.str());
      break;
    }
    if (std::string why = classLabelProblem(v.cls); !why.empty()) {
      result = Validation::fail(RejectReason::kUnknownClass, at() + why);
      break;
    }
  }
  // Voxels 0..i-1 were marked (i itself only if it was a duplicate, whose word is cleared too).
  marks.clear(occ.voxels,
              std::min(i + 1, occ.voxels.size()) - (result.reason == RejectReason::kIndexOutOfGrid));
  return result;
}

Validation validateStamp(double stamp, const FrameLimits& limits) {
  if (!std::isfinite(stamp)) return Validation::fail(RejectReason::kNonFinite, "stamp is NaN/Inf");
  if (std::abs(stamp) > limits.max_abs_stamp) {
    std::ostringstream m;
    m << "stamp " << stamp << " s is outside +-" << limits.max_abs_stamp << " s";
    return Validation::fail(RejectReason::kStampOutOfRange, m.str());
  }
  return {};
}

Validation validateGridAndPose(const GridSpec& grid, const Eigen::Isometry3d& T, double stamp,
                               const FrameLimits& limits) {
  if (auto v = validateGrid(grid, limits); !v.ok()) return v;
  if (auto v = validateStamp(stamp, limits); !v.ok()) return v;
  return validatePose(T, limits);
}

}  // namespace

Validation validateFrame(const ForecastFrame& frame, const FrameLimits& limits) {
  if (auto v = validateSourceId(frame.source_id, limits); !v.ok()) return v;
  if (auto v = validateGridAndPose(frame.grid, frame.T_world_ego, frame.stamp, limits); !v.ok()) return v;
  if (!std::isfinite(frame.dt)) return Validation::fail(RejectReason::kNonFinite, "dt is NaN/Inf");
  if (frame.dt <= 0.0) return Validation::fail(RejectReason::kBadTimeStep, "dt must be > 0 s");
  if (frame.dt > limits.max_dt) {
    std::ostringstream m;
    m << "dt " << frame.dt << " s is longer than the " << limits.max_dt << " s the server accepts";
    return Validation::fail(RejectReason::kBadTimeStep, m.str());
  }
  if (frame.steps.empty())
    return Validation::fail(RejectReason::kSizeMismatch, "frame has no steps; send j = 0..f");
  if (frame.steps.size() > limits.max_steps) {
    std::ostringstream m;
    m << "frame has " << frame.steps.size() << " steps; the server accepts at most " << limits.max_steps;
    return Validation::fail(RejectReason::kOversized, m.str());
  }
  // The last step's time must be a valid stamp too (and layer keys must not overflow).
  if (auto v = validateStamp(frame.stamp + double(frame.steps.size() - 1) * frame.dt, limits); !v.ok())
    return v;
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
      m << "step " << s << " lists " << step.occupancy.voxels.size() << " voxels; the server accepts at most "
        << limits.max_voxels_per_step << " per step";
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
  const uint64_t per_voxel = mapReportsPerVoxel(frame.grid, limits.map_resolution);
  if (uint64_t(total) * per_voxel > limits.max_map_reports) {
    std::ostringstream m;
    m << "frame lists " << total << " voxels of up to " << per_voxel << " map voxels each ("
      << uint64_t(total) * per_voxel << "); the server fuses at most " << limits.max_map_reports
      << " map voxel reports per frame";
    return Validation::fail(RejectReason::kOversized, m.str());
  }
  CellMarks marks(frame.grid.numVoxels());
  for (size_t s = 0; s < frame.steps.size(); ++s)
    if (auto v = validateOccupancy(frame.steps[s].occupancy, frame.grid, "step " + std::to_string(s), marks,
                                   limits);
        !v.ok())
      return v;
  return {};
}

Validation validateObserved(const ObservedFrame& frame, const FrameLimits& limits) {
  if (auto v = validateGridAndPose(frame.grid, frame.T_world_ego, frame.stamp, limits); !v.ok()) return v;
  if (frame.occupancy.voxels.size() > limits.max_voxels_per_step) {
    std::ostringstream m;
    m << "observation lists " << frame.occupancy.voxels.size() << " voxels; the server accepts at most "
      << limits.max_voxels_per_step;
    return Validation::fail(RejectReason::kOversized, m.str());
  }
  CellMarks marks(frame.grid.numVoxels());
  return validateOccupancy(frame.occupancy, frame.grid, "observation", marks, limits);
}

std::string limitsReferenceMarkdown() {
  const FrameLimits d;
  std::ostringstream o;
  o << "| bound | default | refused as |\n|---|---|---|\n";
  o << "| steps per forecast (`limits.max_steps`) | " << d.max_steps << " | `oversized` |\n";
  o << "| voxels per step (`limits.max_voxels_per_step`) | " << d.max_voxels_per_step << " | `oversized` |\n";
  o << "| voxels per frame (`limits.max_total_voxels`) | " << d.max_total_voxels << " | `oversized` |\n";
  o << "| map voxel reports per frame (voxels x ceil(edge / map.resolution) per axis) | " << d.max_map_reports
    << " | `oversized` |\n";
  o << "| grid cells nx * ny * nz | " << d.max_grid_cells << " | `bad_grid` |\n";
  o << "| grid columns nx * ny | " << d.max_grid_columns << " | `bad_grid` |\n";
  o << "| cells along one axis | " << d.max_grid_dim << " | `bad_grid` |\n";
  o << "| voxel edge (m) | >= " << d.min_voxel_size << " and <= " << d.max_voxel_to_map_ratio
    << " x map.resolution | `bad_grid` |\n";
  o << "| pose position, grid origin (m) | the map's octree half span, 32767 x map.resolution | `bad_pose`, "
       "`bad_grid` |\n";
  o << "| quaternion | norm 1 (+-5e-4) | `bad_pose` |\n";
  o << "| stamp, and stamp + f * dt (s) | +-" << d.max_abs_stamp << " | `stamp_out_of_range` |\n";
  o << "| dt (s) | > 0 and <= " << d.max_dt << " | `bad_time_step` |\n";
  o << "| flow, each component (m per step) | +-" << d.max_abs_flow << " | `flow_out_of_range` |\n";
  o << "| source id (bytes) | " << d.max_source_id_bytes << " | `bad_source_id` |\n";
  return o.str();
}

}  // namespace occ4d
