// occ4d-bench fusion: ms per frame and voxel updates/s of TimeLayeredMap::fuse (the fast path)
// beside NaiveLayeredMap (OctoMap search + setNodeValue per covered voxel) on the same frames,
// in the same run. Frames: ~5% occupied, 5 steps, ego yawed so that resampling is exercised.

#include <random>

#include "bench_registry.hpp"
#include "occ4d/server/naive_fusion.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::bench {
namespace {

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
    // Ground: the lowest z layer in a band; then boxes until the target is reached.
    const int ground_z = grid.dims.z() / 4;
    for (int x = 0; x < grid.dims.x(); ++x)
      for (int y = grid.dims.y() / 3; y < 2 * grid.dims.y() / 3; ++y) add({x, y, ground_z}, 11, Eigen::Vector3f::Zero());
    std::mt19937_64 boxes(seed * 31 + 7);  // same boxes every step, shifted by j
    while (int64_t(s.occupancy.voxels.size()) < target) {
      const int bx = int(boxes() % uint64_t(grid.dims.x())), by = int(boxes() % uint64_t(grid.dims.y()));
      const int lx = 8 + int(boxes() % 14), ly = 4 + int(boxes() % 6), lz = 3 + int(boxes() % 6);
      const uint8_t cls = uint8_t(std::vector<int>{4, 10, 15, 16, 7}[boxes() % 5]);
      for (int x = 0; x < lx; ++x)
        for (int y = 0; y < ly; ++y)
          for (int z = 0; z < lz; ++z) add({bx + x + int(j), by + y, ground_z + 1 + z}, cls, Eigen::Vector3f(-1, 0, 0));
    }
    (void)ux;
    (void)uy;
    std::sort(s.occupancy.voxels.begin(), s.occupancy.voxels.end(),
              [](const VoxelReport& a, const VoxelReport& b) { return a.index < b.index; });
    f.steps.push_back(std::move(s));
  }
  return f;
}

struct Case {
  const char* name;
  GridSpec grid;
  double map_resolution;
};

Case caseOf(int i) {
  switch (i) {
    case 0: return {"coarse200x200x16_native", GridSpec::coarse(), 0.512};
    case 1: return {"coarse200x200x16_into_0.2m", GridSpec::coarse(), 0.2};
    default: return {"fine512x512x40", GridSpec::fine(), 0.2};
  }
}

// The server's defaults but for the resolution and a window wide enough for the whole frame:
// past layers are dropped 2 s after their time (map.history_s), so the steady state holds about
// nine layers and every frame also pays for evicting one, as in a running server.
server::MapParams paramsFor(double res) {
  server::MapParams p;
  p.resolution = res;
  p.window_radius = 200;
  return p;
}

// Steady state: each iteration fuses the next frame (0.5 s later) into a map that already holds
// the previous ones, so stored leaves get their free-space updates too.
void BM_Fast(benchmark::State& state) {
  const Case c = caseOf(int(state.range(0)));
  std::vector<ForecastFrame> frames;
  for (int i = 0; i < 4; ++i) frames.push_back(benchFrame(c.grid, 5, 0.05, 11 + uint64_t(i), 0.5 * i));
  server::TimeLayeredMap map(paramsFor(c.map_resolution));
  size_t i = 0, updates = 0;
  double prepare_ms = 0.0, apply_ms = 0.0, cleanup_ms = 0.0;
  for (auto _ : state) {
    ForecastFrame& f = frames[i % frames.size()];  // in place: copying 160 k voxels is not fusion work
    f.stamp = 0.5 * double(i);
    const auto st = map.fuse(f);
    updates += st.map_reports;
    prepare_ms += st.prepare_ms;
    apply_ms += st.apply_ms;
    cleanup_ms += st.cleanup_ms;
    ++i;
  }
  state.counters["map_voxel_updates/s"] = benchmark::Counter(double(updates), benchmark::Counter::kIsRate);
  state.counters["frame_voxels"] = double(frames[0].totalVoxels());
  // Where a frame's time goes: resampling + sorting (outside the lock) vs the tree update (under it).
  state.counters["prepare_ms"] = prepare_ms / double(std::max<size_t>(i, 1));
  state.counters["apply_ms"] = apply_ms / double(std::max<size_t>(i, 1));
  // Fused = visible to queries (prepare + apply); cleanup frees the layer that expired, unlocked.
  state.counters["fused_ms"] = (prepare_ms + apply_ms) / double(std::max<size_t>(i, 1));
  state.counters["cleanup_ms"] = cleanup_ms / double(std::max<size_t>(i, 1));
  state.SetLabel(c.name);
}

void BM_Naive(benchmark::State& state) {
  const Case c = caseOf(int(state.range(0)));
  const ForecastFrame frame = benchFrame(c.grid, uint32_t(state.range(1)), 0.05, 11, 0.0);
  size_t updates = 0;
  for (auto _ : state) {
    server::NaiveLayeredMap map(paramsFor(c.map_resolution));
    updates += map.fuse(frame);
  }
  state.counters["map_voxel_updates/s"] = benchmark::Counter(double(updates), benchmark::Counter::kIsRate);
  state.SetLabel(c.name);
}

BENCHMARK(BM_Fast)->Name("fusion/fast")->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(2.0);
// The naive loop touches every covered voxel: 640 k per step on the coarse grid, 10.5 M on the
// fine one; the fine case runs one step so the baseline stays within a minute.
BENCHMARK(BM_Naive)->Name("fusion/naive")->Args({0, 5})->Args({2, 1})->Unit(benchmark::kMillisecond)->Iterations(1);

void summary(const std::vector<RunResult>& runs, bool json) {
  const RunResult* fast = findRun(runs, "fusion/fast/0");
  const RunResult* naive = findRun(runs, "fusion/naive/0/5");
  const RunResult* fast_fine = findRun(runs, "fusion/fast/2");
  const RunResult* naive_fine = findRun(runs, "fusion/naive/2/1");
  if (!fast || !naive) return;
  const double speedup = naive->real_time_ms / fast->real_time_ms;
  // The target is for the frame to be fused: visible to queries. Freeing the layer that expired
  // happens after the lock is released and is reported beside it (it is in the wall time).
  const double fused = fast->counters.count("fused_ms") ? fast->counters.at("fused_ms") : fast->real_time_ms;
  const double cleanup = fast->counters.count("cleanup_ms") ? fast->counters.at("cleanup_ms") : 0.0;
  const bool target = fused <= 20.0;
  if (json) {
    std::printf("{\"summary\": {\"coarse_fused_ms\": %.3f, \"coarse_cleanup_ms\": %.3f, \"coarse_wall_ms\": %.3f, "
                "\"coarse_naive_ms\": %.3f, \"speedup\": %.1f, \"target_20ms_met\": %s}}\n",
                fused, cleanup, fast->real_time_ms, naive->real_time_ms, speedup, target ? "true" : "false");
    return;
  }
  std::printf("\nsummary (same process):\n");
  std::printf("  200x200x16 x 5 steps, native 0.512 m map: fused (visible to queries) in %.2f ms, then %.2f ms freeing "
              "the expired layer; %.2f ms/frame wall vs naive %.1f ms/frame -> %.0fx; target <= 20 ms: %s\n",
              fused, cleanup, fast->real_time_ms, naive->real_time_ms, speedup, target ? "met" : "NOT met");
  if (fast_fine && naive_fine) {
    const double r_fast = fast_fine->counters.at("map_voxel_updates/s");
    const double r_naive = naive_fine->counters.at("map_voxel_updates/s");
    std::printf("  512x512x40 x 5 steps: fast %.1f ms/frame (%.2e occupied map-voxel updates/s); naive, 1 step: %.1f ms "
                "(%.2e covered-voxel updates/s)\n",
                fast_fine->real_time_ms, r_fast, naive_fine->real_time_ms, r_naive);
  }
}

SuiteRegistrar reg({"fusion", "ms per frame of the fast fusion path vs a naive per-voxel OctoMap loop", summary, {}, {}});

}  // namespace
}  // namespace occ4d::bench
