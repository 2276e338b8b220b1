#pragma once
// Frames built the way a hostile (or buggy) peer builds them: straight into the IDL's C structs,
// with nothing of occ4d's model in between, so that every field can hold what the model could
// not (a 2^30-cell axis, a quaternion of norm 2, a class of 255, a megabyte source id).
// Used by the hostile-frame corpus and by the fuzzers' seed generator.

#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d_frames.h"

namespace occ4d::hostile {

struct RawStep {
  uint32_t j = 0;
  float free_probability = 0.1f;
  std::vector<occ4d_msgs_Voxel> voxels;
};

/// A ForecastFrame sample and the storage it points into (rebuilt by sample()).
struct RawForecast {
  std::string source_id = "hostile";
  uint64_t seq = 1;
  double stamp = 1.5, dt = 0.5;
  occ4d_msgs_Pose pose{0, 0, 0, 1, 0, 0, 0};
  occ4d_msgs_GridSpec grid{-51.2f, -51.2f, -5.0f, 0.512f, 0.512f, 0.5f, 200, 200, 16};
  std::vector<RawStep> steps;

  const occ4d_msgs_ForecastFrame* sample() {
    msg_steps_.resize(steps.size());
    for (size_t s = 0; s < steps.size(); ++s) {
      msg_steps_[s].j = steps[s].j;
      msg_steps_[s].free_probability = steps[s].free_probability;
      msg_steps_[s].voxels._buffer = steps[s].voxels.data();
      msg_steps_[s].voxels._length = msg_steps_[s].voxels._maximum = uint32_t(steps[s].voxels.size());
      msg_steps_[s].voxels._release = false;
    }
    msg_ = {};
    msg_.source_id = source_id.data();
    msg_.seq = seq;
    msg_.stamp = stamp;
    msg_.dt = dt;
    msg_.T_world_ego = pose;
    msg_.grid = grid;
    msg_.steps._buffer = msg_steps_.data();
    msg_.steps._length = msg_.steps._maximum = uint32_t(msg_steps_.size());
    msg_.steps._release = false;
    return &msg_;
  }

 private:
  std::vector<occ4d_msgs_ForecastStep> msg_steps_;
  occ4d_msgs_ForecastFrame msg_{};
};

struct RawObservation {
  std::string source_id = "hostile-eyes";
  uint64_t seq = 1;
  double stamp = 1.5;
  occ4d_msgs_Pose pose{0, 0, 0, 1, 0, 0, 0};
  occ4d_msgs_GridSpec grid{-51.2f, -51.2f, -5.0f, 0.512f, 0.512f, 0.5f, 200, 200, 16};
  float free_probability = 0.1f;
  std::vector<occ4d_msgs_Voxel> voxels;

  const occ4d_msgs_ObservationFrame* sample() {
    msg_ = {};
    msg_.source_id = source_id.data();
    msg_.seq = seq;
    msg_.stamp = stamp;
    msg_.T_world_ego = pose;
    msg_.grid = grid;
    msg_.free_probability = free_probability;
    msg_.voxels._buffer = voxels.data();
    msg_.voxels._length = msg_.voxels._maximum = uint32_t(voxels.size());
    msg_.voxels._release = false;
    return &msg_;
  }

 private:
  occ4d_msgs_ObservationFrame msg_{};
};

/// The raw form of a model frame (a good starting point that hostile cases then bend).
inline RawForecast rawOf(const ForecastFrame& f) {
  RawForecast r;
  r.source_id = f.source_id;
  r.seq = f.sequence;
  r.stamp = f.stamp;
  r.dt = f.dt;
  const Eigen::Quaterniond q(f.T_world_ego.linear());
  const Eigen::Vector3d t = f.T_world_ego.translation();
  r.pose = {t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z()};
  r.grid = {f.grid.origin.x(),         f.grid.origin.y(),         f.grid.origin.z(),
            f.grid.voxel_size.x(),     f.grid.voxel_size.y(),     f.grid.voxel_size.z(),
            uint32_t(f.grid.dims.x()), uint32_t(f.grid.dims.y()), uint32_t(f.grid.dims.z())};
  for (const ForecastStep& s : f.steps) {
    RawStep rs;
    rs.j = s.j;
    rs.free_probability = s.occupancy.free_probability;
    for (const VoxelReport& v : s.occupancy.voxels)
      rs.voxels.push_back({v.index, v.cls, v.probability, v.flow.x(), v.flow.y(), v.flow.z()});
    r.steps.push_back(std::move(rs));
  }
  return r;
}

}  // namespace occ4d::hostile
