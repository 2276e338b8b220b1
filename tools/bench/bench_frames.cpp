#include "bench_frames.hpp"

#include <algorithm>
#include <chrono>
#include <random>
#include <thread>
#include <vector>

namespace occ4d::bench {

/// A driving-like frame: ground (one voxel layer) plus boxes, about `fraction` occupied.
ForecastFrame benchFrame(const GridSpec& grid, uint32_t steps, double fraction, uint64_t seed, double stamp) {
  std::mt19937_64 rng(seed);
  ForecastFrame f;
  f.source_id = "bench";
  f.stamp = stamp;
  f.dt = 0.5;
  f.grid = grid;
  f.T_world_ego.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  f.T_world_ego.translation() = Eigen::Vector3d(3.0 * stamp, 1.0, 0.0);
  const int64_t target = int64_t(double(grid.numVoxels()) * fraction);
  std::uniform_int_distribution<int> ux(0, grid.dims.x() - 1), uy(0, grid.dims.y() - 1);
  for (uint32_t j = 0; j < steps; ++j) {
    ForecastStep s;
    s.j = j;
    s.occupancy.free_probability = 0.1f;
    std::vector<uint8_t> used(size_t(grid.numVoxels()), 0);
    auto add = [&](const Eigen::Vector3i& c, uint8_t cls, const Eigen::Vector3f& flow) {
      if (!grid.containsCell(c)) return;
      const uint32_t i = grid.linearIndex(c);
      if (used[i]) return;
      used[i] = 1;
      s.occupancy.voxels.push_back({i, cls, 0.9f, flow});
    };
    // Ground: the lowest z layer in a band (a third of the grid's width, or narrower so that it
    // is at most half the target: the occupancy sweep's 1 % frames); then boxes until the target.
    const int ground_z = grid.dims.z() / 4;
    const int band = std::min<int>(grid.dims.y() / 3, int(std::max<int64_t>(1, target / 2 / grid.dims.x())));
    for (int x = 0; x < grid.dims.x(); ++x)
      for (int y = grid.dims.y() / 3; y < grid.dims.y() / 3 + band; ++y)
        add({x, y, ground_z}, 11, Eigen::Vector3f::Zero());
    std::mt19937_64 boxes(seed * 31 + 7);  // same boxes every step, shifted by j
    while (int64_t(s.occupancy.voxels.size()) < target) {
      const int bx = int(boxes() % uint64_t(grid.dims.x())), by = int(boxes() % uint64_t(grid.dims.y()));
      const int lx = 8 + int(boxes() % 14), ly = 4 + int(boxes() % 6), lz = 3 + int(boxes() % 6);
      const uint8_t cls = uint8_t(std::vector<int>{4, 10, 15, 16, 7}[boxes() % 5]);
      for (int x = 0; x < lx; ++x)
        for (int y = 0; y < ly; ++y)
          for (int z = 0; z < lz; ++z)
            add({bx + x + int(j), by + y, ground_z + 1 + z}, cls, Eigen::Vector3f(-1, 0, 0));
    }
    (void)ux;
    (void)uy;
    std::sort(s.occupancy.voxels.begin(), s.occupancy.voxels.end(),
              [](const VoxelReport& a, const VoxelReport& b) { return a.index < b.index; });
    f.steps.push_back(std::move(s));
  }
  return f;
}

double fuseIntoServer(client::FramePublisher& pub, client::Client& c, const ForecastFrame& frame,
                      uint64_t fused, double* publish_ms) {
  const auto t0 = std::chrono::steady_clock::now();
  pub.publish(frame);
  if (publish_ms)
    *publish_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  for (;;) {
    const client::ServerStatus s = c.status();
    if (s.frames_fused >= fused) return s.fuse_ms_last;
    if (std::chrono::steady_clock::now() > deadline) return -1.0;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace occ4d::bench
