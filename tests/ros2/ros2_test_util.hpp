#pragma once
// Plain Cyclone readers for the ROS 2 output tests: the QoS of the ROS 2 subscribers they stand
// for, and a take loop with a deadline (no fixed sleeps: the machine may be loaded).

#include <dds/dds.h>
#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <string>
#include <thread>

#include "occ4d/client/publisher.hpp"

namespace occ4d::testing {

enum class Subscriber {
  kRviz,        ///< RViz2's displays: reliable, volatile, keep-last 5
  kEcho,        ///< `ros2 topic echo` made to match anything: best effort, volatile, keep-last 10
  kTfListener,  ///< tf2_ros's /tf listener: reliable, volatile, keep-last 100
  kTfStatic,    ///< tf2_ros's /tf_static listener: reliable, transient-local, keep-last 100
  kLatched,     ///< a reader that wants the last sample: reliable, transient-local, keep-last 1
};

inline dds_entity_t makeReader(dds_entity_t participant, const dds_topic_descriptor_t* type,
                               const std::string& name, Subscriber kind) {
  const dds_entity_t topic = dds_create_topic(participant, type, name.c_str(), nullptr, nullptr);
  EXPECT_GT(topic, 0) << name;
  dds_qos_t* qos = dds_create_qos();
  const bool best_effort = kind == Subscriber::kEcho;
  dds_qset_reliability(qos, best_effort ? DDS_RELIABILITY_BEST_EFFORT : DDS_RELIABILITY_RELIABLE,
                       DDS_SECS(1));
  const bool latched = kind == Subscriber::kTfStatic || kind == Subscriber::kLatched;
  dds_qset_durability(qos, latched ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  const int depth = kind == Subscriber::kRviz      ? 5
                    : kind == Subscriber::kEcho    ? 10
                    : kind == Subscriber::kLatched ? 1
                                                   : 100;
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, depth);
  const dds_entity_t r = dds_create_reader(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  EXPECT_GT(r, 0) << name;
  return r;
}

/// Takes samples of type T from `reader` and hands each to `f` until it returns true (then true)
/// or `timeout` passes (then false).
template <class T>
bool takeUntil(dds_entity_t reader, const std::function<bool(const T&)>& f,
               std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    void* samples[8] = {nullptr};
    dds_sample_info_t info[8];
    const int n = dds_take(reader, samples, info, 8, 8);
    bool done = false;
    for (int i = 0; i < n && !done; ++i)
      if (info[i].valid_data) done = f(*static_cast<const T*>(samples[i]));
    if (n > 0) dds_return_loan(reader, samples, n);
    if (done) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    if (n <= 0) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

/// How many valid samples `reader` receives within `window` (an absence check needs a window).
template <class T>
int countFor(dds_entity_t reader, std::chrono::milliseconds window) {
  int count = 0;
  takeUntil<T>(
      reader, [&](const T&) { return ++count, false; }, window);
  return count;
}

inline double secondsOf(int32_t sec, uint32_t nanosec) { return sec + 1e-9 * nanosec; }

/// The frame the ROS 2 tests publish: one source, two steps of a 40 x 40 x 20 grid at 0.2 m
/// (ego frame x, y in [-4, 4], z in [-2, 2]) with the ego at world `ego_x` and yaw `yaw`; a car of
/// 4 x 2 x 2 voxels at cells (25.., 20.., 10..) that moves +2 cells in x per step. Every cell is
/// observed (no mask): all the others are free.
inline ForecastFrame carFrame(const std::string& source, double stamp, double ego_x, double yaw) {
  ForecastFrame f;
  f.source_id = source;
  f.stamp = stamp;
  f.T_world_ego = Eigen::Translation3d(ego_x, 0, 0) * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
  f.grid.origin = {-4.f, -4.f, -2.f};
  f.grid.voxel_size = {0.2f, 0.2f, 0.2f};
  f.grid.dims = {40, 40, 20};
  for (uint32_t j = 0; j < 2; ++j) {
    ForecastStep s;
    s.j = j;
    for (int x = 0; x < 4; ++x)
      for (int y = 0; y < 2; ++y)
        for (int z = 0; z < 2; ++z) {
          VoxelReport v;
          v.index = f.grid.linearIndex(Eigen::Vector3i(25 + x + 2 * int(j), 20 + y, 10 + z));
          v.cls = 4;
          v.probability = 0.95f;
          v.flow = Eigen::Vector3f(-1.f, 0.f, 0.f);
          s.occupancy.voxels.push_back(v);
        }
    f.steps.push_back(s);
  }
  return f;
}

}  // namespace occ4d::testing
