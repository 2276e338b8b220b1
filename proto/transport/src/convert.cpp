#include "occ4d/transport/convert.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace occ4d::transport {

occ4d_msgs_Pose toMsg(const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  const Eigen::Vector3d t = T.translation();
  return {t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z()};
}

Eigen::Isometry3d toModel(const occ4d_msgs_Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  Eigen::Quaterniond q(p.qw, p.qx, p.qy, p.qz);
  const double n = q.norm();
  if (!(n > 1e-9) || !std::isfinite(n)) {
    T.matrix().setConstant(std::numeric_limits<double>::quiet_NaN());
    return T;
  }
  q.coeffs() /= n;
  // q v q* of a quaternion of norm n rotates and scales by n^2: keep the scale, so that
  // validatePose names a non-unit quaternion (2, 0, 0, 0) instead of it being normalised away.
  T.linear() = q.toRotationMatrix() * (n * n);
  T.translation() = Eigen::Vector3d(p.x, p.y, p.z);
  return T;
}

occ4d_msgs_GridSpec toMsg(const GridSpec& g) {
  return {g.origin.x(),     g.origin.y(),         g.origin.z(),         g.voxel_size.x(),    g.voxel_size.y(),
          g.voxel_size.z(), uint32_t(g.dims.x()), uint32_t(g.dims.y()), uint32_t(g.dims.z())};
}

GridSpec toModel(const occ4d_msgs_GridSpec& g) {
  GridSpec s;
  s.origin = {g.origin_x, g.origin_y, g.origin_z};
  s.voxel_size = {g.voxel_x, g.voxel_y, g.voxel_z};
  // Clamp into int range; a huge count then fails GridSpec::isValid with a message.
  auto dim = [](uint32_t v) { return int(std::min<uint32_t>(v, uint32_t(std::numeric_limits<int>::max()))); };
  s.dims = {dim(g.nx), dim(g.ny), dim(g.nz)};
  return s;
}

namespace {
occ4d_msgs_Voxel toMsg(const VoxelReport& v) {
  return {v.index, v.cls, v.probability, v.flow.x(), v.flow.y(), v.flow.z()};
}
VoxelReport toModel(const occ4d_msgs_Voxel& v) {
  return {v.index, v.cls, v.probability, Eigen::Vector3f(v.flow_x, v.flow_y, v.flow_z)};
}

/// Points a DDS byte sequence at `bytes` (which the sample holder owns).
dds_sequence_uint8 borrow(std::vector<uint8_t>& bytes) {
  dds_sequence_uint8 seq{};
  seq._buffer = bytes.data();
  seq._length = seq._maximum = uint32_t(bytes.size());
  seq._release = false;
  return seq;
}

std::vector<uint8_t> copyOf(const dds_sequence_uint8& seq) {
  if (seq._length == 0 || seq._buffer == nullptr) return {};
  return {seq._buffer, seq._buffer + seq._length};
}
}  // namespace

ForecastFrameSample::ForecastFrameSample(const ForecastFrame& frame) : source_(frame.source_id) {
  voxels_.resize(frame.steps.size());
  masks_.resize(frame.steps.size());
  steps_.resize(frame.steps.size());
  for (size_t s = 0; s < frame.steps.size(); ++s) {
    const auto& in = frame.steps[s].occupancy.voxels;
    voxels_[s].reserve(in.size());
    for (const auto& v : in) voxels_[s].push_back(toMsg(v));
    steps_[s].j = frame.steps[s].j;
    steps_[s].free_probability = frame.steps[s].occupancy.free_probability;
    steps_[s].voxels._buffer = voxels_[s].data();
    steps_[s].voxels._length = steps_[s].voxels._maximum = uint32_t(voxels_[s].size());
    steps_[s].voxels._release = false;
    masks_[s] = frame.steps[s].occupancy.observed_mask;
    steps_[s].observed_mask = borrow(masks_[s]);
  }
  msg_.source_id = source_.data();
  msg_.seq = frame.sequence;
  msg_.stamp = frame.stamp;
  msg_.dt = frame.dt;
  msg_.T_world_ego = toMsg(frame.T_world_ego);
  msg_.grid = toMsg(frame.grid);
  msg_.steps._buffer = steps_.data();
  msg_.steps._length = msg_.steps._maximum = uint32_t(steps_.size());
  msg_.steps._release = false;
}

ObservationFrameSample::ObservationFrameSample(const ObservedFrame& frame, const std::string& source_id,
                                               uint64_t seq)
    : source_(source_id), mask_(frame.occupancy.observed_mask) {
  voxels_.reserve(frame.occupancy.voxels.size());
  for (const auto& v : frame.occupancy.voxels) voxels_.push_back(toMsg(v));
  msg_.source_id = source_.data();
  msg_.seq = seq;
  msg_.stamp = frame.stamp;
  msg_.T_world_ego = toMsg(frame.T_world_ego);
  msg_.grid = toMsg(frame.grid);
  msg_.free_probability = frame.occupancy.free_probability;
  msg_.voxels._buffer = voxels_.data();
  msg_.voxels._length = msg_.voxels._maximum = uint32_t(voxels_.size());
  msg_.voxels._release = false;
  msg_.observed_mask = borrow(mask_);
}

ForecastFrame toModel(const occ4d_msgs_ForecastFrame& msg) {
  ForecastFrame f;
  toModel(msg, &f);
  return f;
}

void toModel(const occ4d_msgs_ForecastFrame& msg, ForecastFrame* into) {
  ForecastFrame& f = *into;
  f.source_id.assign(msg.source_id ? msg.source_id : "");
  f.sequence = msg.seq;
  f.stamp = msg.stamp;
  f.dt = msg.dt;
  f.T_world_ego = toModel(msg.T_world_ego);
  f.grid = toModel(msg.grid);
  f.steps.resize(msg.steps._length);
  for (uint32_t s = 0; s < msg.steps._length; ++s) {
    const occ4d_msgs_ForecastStep& in = msg.steps._buffer[s];
    ForecastStep& out = f.steps[s];
    out.j = in.j;
    out.occupancy.free_probability = in.free_probability;
    std::vector<VoxelReport>& voxels = out.occupancy.voxels;
    voxels.resize(in.voxels._length);
    VoxelReport* to = voxels.data();
    for (uint32_t i = 0; i < in.voxels._length; ++i) to[i] = toModel(in.voxels._buffer[i]);
    if (in.observed_mask._length == 0 || in.observed_mask._buffer == nullptr)
      out.occupancy.observed_mask.clear();
    else
      out.occupancy.observed_mask.assign(in.observed_mask._buffer,
                                         in.observed_mask._buffer + in.observed_mask._length);
  }
}

ObservedFrame toModel(const occ4d_msgs_ObservationFrame& msg, std::string* source_id, uint64_t* seq) {
  ObservedFrame f;
  if (source_id) *source_id = msg.source_id ? msg.source_id : "";
  if (seq) *seq = msg.seq;
  f.stamp = msg.stamp;
  f.T_world_ego = toModel(msg.T_world_ego);
  f.grid = toModel(msg.grid);
  f.occupancy.free_probability = msg.free_probability;
  f.occupancy.voxels.reserve(msg.voxels._length);
  for (uint32_t i = 0; i < msg.voxels._length; ++i)
    f.occupancy.voxels.push_back(toModel(msg.voxels._buffer[i]));
  f.occupancy.observed_mask = copyOf(msg.observed_mask);
  return f;
}

uint64_t largestFrameSampleBytes(const FrameLimits& limits) {
  // CDR: a Voxel is uint32 + uint8 + 3 padding + 4 floats = 24 bytes; sequences and strings
  // carry a 4-byte length (and up to 7 bytes of padding before 8-byte fields).
  constexpr uint64_t kVoxelBytes = 24;
  constexpr uint64_t kHeaderBytes =
      4 + 8 + 8 + 8 + 7 * 8 + 6 * 4 + 3 * 4 + 4 + 64;  // ids, stamps, pose, grid
  const uint64_t mask_bytes = (uint64_t(std::max<int64_t>(limits.max_grid_cells, 0)) + 7) / 8;
  const uint64_t steps = std::max<uint64_t>(uint64_t(limits.max_steps), 1);
  const uint64_t per_step = 4 + 4 + 4 + 4 + mask_bytes + 8;
  const uint64_t voxels =
      std::min<uint64_t>(uint64_t(limits.max_total_voxels), uint64_t(limits.max_voxels_per_step) * steps);
  // An observation is one step's worth: at most max_voxels_per_step voxels and one mask.
  return kHeaderBytes + limits.max_source_id_bytes + steps * per_step + voxels * kVoxelBytes;
}

}  // namespace occ4d::transport
