#pragma once
// Frames for map tests: random occupancy on either grid, with a pose.

#include <random>
#include <vector>

#include "occ4d/model/frame.hpp"

namespace occ4d::testing {

inline ForecastFrame randomFrame(const GridSpec& grid, uint32_t steps, double occupied_fraction,
                                 uint64_t seed, const Eigen::Isometry3d& T_world_ego, double stamp) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::uniform_int_distribution<int> cls(1, 16);
  ForecastFrame f;
  f.source_id = "test";
  f.stamp = stamp;
  f.dt = 0.5;
  f.T_world_ego = T_world_ego;
  f.grid = grid;
  const int64_t n = grid.numVoxels();
  for (uint32_t j = 0; j < steps; ++j) {
    ForecastStep s;
    s.j = j;
    s.occupancy.free_probability = 0.05f + 0.1f * u(rng);
    const size_t count = size_t(double(n) * occupied_fraction);
    std::vector<uint32_t> idx;
    for (size_t i = 0; i < count; ++i) idx.push_back(uint32_t(rng() % uint64_t(n)));
    std::sort(idx.begin(), idx.end());
    idx.erase(std::unique(idx.begin(), idx.end()), idx.end());
    for (uint32_t i : idx)
      s.occupancy.voxels.push_back(
          {i, uint8_t(cls(rng)), 0.5f + 0.5f * u(rng), Eigen::Vector3f(u(rng) - 0.5f, u(rng) - 0.5f, 0.f)});
    f.steps.push_back(std::move(s));
  }
  return f;
}

/// An observed-cell mask (OccupancyGrid::observed_mask) with about `fraction` of the cells set:
/// whole observed x-columns of random length from the sensor side (as rays from an ego at the
/// grid's -x edge would leave them), and single cells flipped at random, so that the mask's edges
/// fall everywhere in a cell's neighbourhood.
inline std::vector<uint8_t> randomMask(const GridSpec& grid, double fraction, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<uint8_t> mask(size_t((grid.numVoxels() + 7) / 8), 0);
  auto set = [&](uint32_t i, bool on) {
    if (on)
      mask[i >> 3] = uint8_t(mask[i >> 3] | (1u << (i & 7u)));
    else
      mask[i >> 3] = uint8_t(mask[i >> 3] & ~(1u << (i & 7u)));
  };
  for (int y = 0; y < grid.dims.y(); ++y)
    for (int z = 0; z < grid.dims.z(); ++z) {
      const int reach = int(2.0 * fraction * u(rng) * grid.dims.x());
      for (int x = 0; x < grid.dims.x(); ++x) set(grid.linearIndex({x, y, z}), x < reach);
    }
  for (int64_t i = 0; i < grid.numVoxels(); ++i)
    if (u(rng) < 0.1) set(uint32_t(i), u(rng) < fraction);
  return mask;
}

/// A small grid so that exhaustive comparisons stay quick.
inline GridSpec smallGrid(float voxel) {
  GridSpec g;
  g.voxel_size = Eigen::Vector3f::Constant(voxel);
  g.dims = {24, 20, 6};
  g.origin = -0.5f * g.voxel_size.cwiseProduct(g.dims.cast<float>());
  return g;
}

inline Eigen::Isometry3d pose(double x, double y, double yaw) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

}  // namespace occ4d::testing
