// occ4d-bench fusion: ms per frame and voxel updates/s of TimeLayeredMap::fuse (the fast path)
// beside NaiveLayeredMap (OctoMap search + setNodeValue per covered voxel) on the same frames,
// in the same run. Frames: ~5% occupied, 5 steps, ego yawed so that resampling is exercised.

#include <cmath>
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
      for (int y = grid.dims.y() / 3; y < 2 * grid.dims.y() / 3; ++y)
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

struct Case {
  const char* name;
  GridSpec grid;
  double map_resolution;
};

Case caseOf(int i) {
  switch (i) {
    case 0:
      return {"coarse200x200x16_native", GridSpec::coarse(), 0.512};
    case 1:
      return {"coarse200x200x16_into_0.2m", GridSpec::coarse(), 0.2};
    default:
      return {"fine512x512x40", GridSpec::fine(), 0.2};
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
BENCHMARK(BM_Naive)
    ->Name("fusion/naive")
    ->Args({0, 5})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

// ---- A real-sized coarse sweep into the default map (issue 12 item 6): what a 2 Hz stream of
// single LiDAR sweeps costs the server with its default configuration (0.2 m map).

/// A street in the ego's heading frame, repeating every kStreetPeriod m along it: ground, parked
/// cars on both sides, building fronts with gaps. Returns the class hit at `p` (0: nothing).
constexpr float kStreetPeriod = 16.0f;
uint8_t streetAt(float along, float y, float z) {
  const float a = along - kStreetPeriod * std::floor(along / kStreetPeriod);
  if (z <= -1.9f) return std::abs(y) < 40.0f ? 11 : 0;  // driveable surface
  const float car_x = a - 8.0f * std::floor(a / 8.0f);
  if (car_x < 4.5f && std::abs(std::abs(y) - 4.5f) < 0.95f && z < -0.3f) return 4;     // parked car
  if (std::abs(y) >= 11.0f && std::abs(y) < 11.6f && z < 2.9f && a > 4.0f) return 15;  // manmade
  const float tree_x = a - 10.0f * std::floor(a / 10.0f) - 5.0f, tree_y = std::abs(y) - 8.0f;
  if (z > -0.5f && tree_x * tree_x + tree_y * tree_y < 2.25f) return 16;  // vegetation
  if (std::abs(y) >= 20.0f && z < 2.9f) return 15;  // buildings set back beyond the gaps
  return 0;
}

/// One sweep of a 32-beam LiDAR (about 35 k rays, as nuScenes' LIDAR_TOP) at `along` m down the
/// street, cast through the coarse grid: the cell of each return is occupied, the cells before it
/// observed, the rest unobserved (as occ4d-import's visibility mask). Then five steps of it, each
/// with the sweep's mask, as the server's forecaster sends a static scene.
ForecastFrame sweepFrame(const GridSpec& grid, float along) {
  std::vector<uint8_t> hit_class(size_t(grid.numVoxels()), 0), seen(size_t(grid.numVoxels()), 0);
  constexpr int kBeams = 32, kAzimuths = 1085;
  constexpr float kStep = 0.1f, kRange = 70.0f;
  for (int b = 0; b < kBeams; ++b) {
    const float elevation = (-30.67f + 41.33f * float(b) / float(kBeams - 1)) * float(M_PI) / 180.0f;
    for (int a = 0; a < kAzimuths; ++a) {
      const float azimuth = 2.0f * float(M_PI) * float(a) / float(kAzimuths);
      const Eigen::Vector3f dir(std::cos(elevation) * std::cos(azimuth),
                                std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
      for (float r = kStep; r < kRange; r += kStep) {
        const Eigen::Vector3f p = r * dir;
        const Eigen::Vector3i c = grid.cellOf(p);
        if (!grid.containsCell(c)) break;
        const uint32_t i = grid.linearIndex(c);
        seen[i] = 1;
        if (const uint8_t cls = streetAt(along + p.x(), p.y(), p.z())) {
          if (!hit_class[i]) hit_class[i] = cls;
          break;
        }
      }
    }
  }
  OccupancyGrid occ;
  occ.free_probability = 0.12f;
  occ.observed_mask.assign(size_t((grid.numVoxels() + 7) / 8), 0);
  for (uint32_t i = 0; i < uint32_t(grid.numVoxels()); ++i) {
    if (seen[i]) occ.observed_mask[i >> 3] = uint8_t(occ.observed_mask[i >> 3] | (1u << (i & 7u)));
    if (hit_class[i]) occ.voxels.push_back({i, hit_class[i], 0.9f, Eigen::Vector3f::Zero()});
  }
  ForecastFrame f;
  f.source_id = "bench-sweep";
  f.dt = 0.5;
  f.grid = grid;
  for (uint32_t j = 0; j < 5; ++j) {
    ForecastStep s;
    s.j = j;
    s.occupancy = occ;
    f.steps.push_back(s);
  }
  return f;
}

// Steady state of a drive at 8 m/s (4 m per 0.5 s frame), heading yawed 0.3 rad in the world:
// every frame lands 4 m further on, so most of its map voxels are new leaves, as on the road.
void BM_RealSizedSweep(benchmark::State& state) {
  const GridSpec grid = GridSpec::coarse();
  constexpr float kMetresPerFrame = 4.0f;
  std::vector<ForecastFrame> frames;  // the street repeats every 4 frames
  for (int i = 0; i < int(kStreetPeriod / kMetresPerFrame); ++i)
    frames.push_back(sweepFrame(grid, kMetresPerFrame * float(i)));
  server::TimeLayeredMap map{server::MapParams{}};  // the server's defaults: 0.2 m map
  const double yaw = 0.3;
  size_t i = 0, updates = 0;
  double prepare_ms = 0.0, apply_ms = 0.0, cleanup_ms = 0.0;
  for (auto _ : state) {
    ForecastFrame& f = frames[i % frames.size()];
    f.stamp = 0.5 * double(i);
    f.T_world_ego = Eigen::Isometry3d::Identity();
    f.T_world_ego.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    f.T_world_ego.translation() =
        double(kMetresPerFrame) * double(i) * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.0);
    const auto st = map.fuse(f);
    updates += st.map_reports;
    prepare_ms += st.prepare_ms;
    apply_ms += st.apply_ms;
    cleanup_ms += st.cleanup_ms;
    ++i;
  }
  const double n = double(std::max<size_t>(i, 1));
  size_t observed = 0;
  for (uint8_t byte : frames[0].steps[0].occupancy.observed_mask)
    observed += size_t(__builtin_popcount(byte));
  state.counters["sweep_voxels"] = double(frames[0].steps[0].occupancy.voxels.size());
  state.counters["observed_pct"] = 100.0 * double(observed) / double(grid.numVoxels());
  state.counters["map_reports"] = double(updates) / n;
  state.counters["prepare_ms"] = prepare_ms / n;
  state.counters["apply_ms"] = apply_ms / n;
  state.counters["fused_ms"] = (prepare_ms + apply_ms) / n;
  state.counters["cleanup_ms"] = cleanup_ms / n;
  state.SetLabel("coarse sweep, 5 masked steps, into the default 0.2 m map");
}
BENCHMARK(BM_RealSizedSweep)
    ->Name("fusion/real_sized_sweep_into_default")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(4.0);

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
  const RunResult* sweep = findRun(runs, "fusion/real_sized_sweep_into_default");
  const double sweep_fused = !sweep                              ? 0.0
                             : sweep->counters.count("fused_ms") ? sweep->counters.at("fused_ms")
                                                                 : sweep->real_time_ms;
  if (json) {
    std::printf(
        "{\"summary\": {\"coarse_fused_ms\": %.3f, \"coarse_cleanup_ms\": %.3f, \"coarse_wall_ms\": %.3f, "
        "\"coarse_naive_ms\": %.3f, \"speedup\": %.1f, \"target_20ms_met\": %s, "
        "\"sweep_into_default_fused_ms\": %.3f, \"sweep_over_coarse_native\": %.2f}}\n",
        fused, cleanup, fast->real_time_ms, naive->real_time_ms, speedup, target ? "true" : "false",
        sweep_fused, sweep ? sweep_fused / fused : 0.0);
    return;
  }
  std::printf("\nsummary (same process):\n");
  std::printf(
      "  200x200x16 x 5 steps, native 0.512 m map: fused (visible to queries) in %.2f ms, then %.2f ms "
      "freeing "
      "the expired layer; %.2f ms/frame wall vs naive %.1f ms/frame -> %.0fx; target <= 20 ms: %s\n",
      fused, cleanup, fast->real_time_ms, naive->real_time_ms, speedup, target ? "met" : "NOT met");
  if (sweep) {
    // The period of a 2 Hz stream is 500 ms; the baseline case is the native 0.512 m frame above.
    std::printf(
        "  real-sized coarse sweep (%.0f voxels, %.1f %% observed) x 5 steps into the default 0.2 m map: "
        "fused "
        "in %.1f ms = %.2fx the native-map baseline's %.2f ms; %.1f %% of the 500 ms between 2 Hz frames\n",
        sweep->counters.at("sweep_voxels"), sweep->counters.at("observed_pct"), sweep_fused,
        sweep_fused / fused, fused, 100.0 * sweep_fused / 500.0);
  }
  if (fast_fine && naive_fine) {
    const double r_fast = fast_fine->counters.at("map_voxel_updates/s");
    const double r_naive = naive_fine->counters.at("map_voxel_updates/s");
    std::printf(
        "  512x512x40 x 5 steps: fast %.1f ms/frame (%.2e occupied map-voxel updates/s); naive, 1 step: %.1f "
        "ms "
        "(%.2e covered-voxel updates/s)\n",
        fast_fine->real_time_ms, r_fast, naive_fine->real_time_ms, r_naive);
  }
}

SuiteRegistrar reg(
    {"fusion", "ms per frame of the fast fusion path vs a naive per-voxel OctoMap loop", summary, {}, {}});

}  // namespace
}  // namespace occ4d::bench
