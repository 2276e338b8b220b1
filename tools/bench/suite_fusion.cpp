// occ4d-bench fusion: ms per frame and voxel updates/s of TimeLayeredMap::fuse (the fast path)
// beside NaiveLayeredMap (OctoMap search + setNodeValue per covered voxel) on the same frames,
// in the same run. Frames: ~5% occupied, 5 steps, ego yawed so that resampling is exercised.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "bench_frames.hpp"
#include "bench_registry.hpp"
#include "bench_server.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/server/naive_fusion.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::bench {
namespace {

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

constexpr size_t kWarmupFrames = 12;

/// Steady state: each iteration fuses the next frame (0.5 s later) into a map that already holds
/// the previous ones, so stored leaves get their free-space updates too.
/// Steady-state fusion of frames of `grid` about `fraction` occupied into a map of `resolution`;
/// the counters of BM_Fast. fused_p50_ms is the median of the frames' prepare + apply times (the
/// machine is shared: a median is steadier than the mean beside it).
void steadyFusion(benchmark::State& state, const GridSpec& grid, double resolution, double fraction) {
  std::vector<ForecastFrame> frames;
  for (int i = 0; i < 4; ++i) frames.push_back(benchFrame(grid, 5, fraction, 11 + uint64_t(i), 0.5 * i));
  server::TimeLayeredMap map(paramsFor(resolution));
  size_t i = 0, updates = 0;
  // Untimed, until the map holds its steady-state layers (history and future: nine) and one
  // expires per frame, as in a server that has been streaming for a second or more.
  for (; i < kWarmupFrames; ++i) {
    frames[i % frames.size()].stamp = 0.5 * double(i);
    map.fuse(frames[i % frames.size()]);
  }
  const size_t first = i;
  double prepare_ms = 0.0, apply_ms = 0.0, cleanup_ms = 0.0;
  std::vector<double> fused;
  for (auto _ : state) {
    ForecastFrame& f = frames[i % frames.size()];  // in place: copying 160 k voxels is not fusion work
    f.stamp = 0.5 * double(i);
    const auto st = map.fuse(f);
    updates += st.map_reports;
    prepare_ms += st.prepare_ms;
    apply_ms += st.apply_ms;
    cleanup_ms += st.cleanup_ms;
    fused.push_back(st.prepare_ms + st.apply_ms);
    ++i;
  }
  i -= first;  // timed frames
  state.counters["fused_p50_ms"] = percentile(fused, 0.5);
  state.counters["map_reports"] = double(updates) / double(std::max<size_t>(i, 1));
  state.counters["map_voxel_updates/s"] = benchmark::Counter(double(updates), benchmark::Counter::kIsRate);
  state.counters["frame_voxels"] = double(frames[0].totalVoxels());
  // Where a frame's time goes: resampling + sorting (outside the lock) vs the tree update (under it).
  state.counters["prepare_ms"] = prepare_ms / double(std::max<size_t>(i, 1));
  state.counters["apply_ms"] = apply_ms / double(std::max<size_t>(i, 1));
  // Fused = visible to queries (prepare + apply); cleanup frees the layer that expired, unlocked.
  state.counters["fused_ms"] = (prepare_ms + apply_ms) / double(std::max<size_t>(i, 1));
  state.counters["cleanup_ms"] = cleanup_ms / double(std::max<size_t>(i, 1));
}

void BM_Fast(benchmark::State& state) {
  const Case c = caseOf(int(state.range(0)));
  steadyFusion(state, c.grid, c.map_resolution, 0.05);
  state.SetLabel(c.name);
}

// Fusion cost over occupancy: the coarse native case at 1 .. 20 % occupied (argument: percent).
void BM_Occupancy(benchmark::State& state) {
  steadyFusion(state, GridSpec::coarse(), 0.512, 0.01 * double(state.range(0)));
  state.SetLabel("coarse200x200x16_native, " + std::to_string(state.range(0)) + " % occupied");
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
BENCHMARK(BM_Occupancy)
    ->Name("fusion/occupancy_pct")
    ->Arg(1)
    ->Arg(2)
    ->Arg(5)
    ->Arg(10)
    ->Arg(15)
    ->Arg(20)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.5);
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

// ---- The first frame into a fresh server (issue 29 item 3): a real occ4d-server process with its
// default configuration (0.2 m map), its map empty, fed the real-sized sweeps above one after
// another as a 2 Hz drive would; the server's own fuse time of each (status: fuse_ms_last).
// Every layer of the first frame is new and its memory has never been touched; the later frames
// (one new layer each) are the baseline, in the same process and run.
constexpr int kFirstFrameDomain = 139;  // listed in tests/integration/test_domains.hpp
constexpr int kFirstFrameServers = 3;   // fresh processes: the first frame happens once in each
constexpr int kFramesPerServer = 6;

void BM_FirstFrameIntoFreshServer(benchmark::State& state) {
  const GridSpec grid = GridSpec::coarse();
  constexpr float kMetresPerFrame = 4.0f;
  std::vector<ForecastFrame> frames;
  for (int i = 0; i < int(kStreetPeriod / kMetresPerFrame); ++i)
    frames.push_back(sweepFrame(grid, kMetresPerFrame * float(i)));
  std::vector<double> first, later;
  bool failed = false;
  for (auto _ : state) {
    for (int s = 0; s < kFirstFrameServers && !failed; ++s) {
      BenchServer server;
      if (!server.start(kFirstFrameDomain, {}, /*feed_demo=*/false)) {
        failed = true;
        break;
      }
      client::FramePublisher pub(server.options());
      client::Client c(server.options());
      if (!pub.waitForServer(std::chrono::seconds(10))) {
        failed = true;
        break;
      }
      const double yaw = 0.3;
      for (int i = 0; i < kFramesPerServer; ++i) {
        ForecastFrame f = frames[size_t(i) % frames.size()];
        f.stamp = 0.5 * double(i);
        f.T_world_ego.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        f.T_world_ego.translation() =
            double(kMetresPerFrame) * double(i) * Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.0);
        const double ms = fuseIntoServer(pub, c, f, uint64_t(i + 1));
        if (ms < 0) {
          std::fprintf(stderr, "occ4d-bench fusion: frame %d was not fused within 60 s\n", i);
          failed = true;
          break;
        }
        (i == 0 ? first : later).push_back(ms);
      }
    }
  }
  if (failed) {
    state.SkipWithError("the fresh server did not start or fuse");
    return;
  }
  state.counters["first_p50_ms"] = percentile(first, 0.5);
  state.counters["first_max_ms"] = *std::max_element(first.begin(), first.end());
  state.counters["later_p50_ms"] = percentile(later, 0.5);
  state.SetLabel("real-sized sweeps into fresh default servers: the first frame vs the later ones");
}
BENCHMARK(BM_FirstFrameIntoFreshServer)
    ->Name("fusion/first_frame_into_fresh_server")
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

constexpr double kTargetCoarseMs = 20.0;
constexpr double kTargetFineMs = 100.0;        // a 10 Hz stream of fine frames keeps up
constexpr double kTargetFirstFrameMs = 100.0;  // issue 29: the first real-sized frame, empty map
constexpr double kTargetLinearR2 = 0.98;
constexpr int kOccupancyPcts[] = {1, 2, 5, 10, 15, 20};

Figures figures(const std::vector<RunResult>& runs) {
  auto c = [&](const std::string& name, const char* key) { return counterOf(runs, name, key); };
  auto wall = [&](const char* name) {
    const RunResult* r = findRun(runs, name);
    return r ? r->real_time_ms : -1.0;
  };
  const double coarse = c("fusion/fast/0", "fused_p50_ms"), fine = c("fusion/fast/2", "fused_p50_ms");
  const double first = c("fusion/first_frame_into_fresh_server", "first_p50_ms");
  const double later = c("fusion/first_frame_into_fresh_server", "later_p50_ms");
  const double naive = wall("fusion/naive/0/5"), coarse_wall = wall("fusion/fast/0");
  // Cost over occupancy: fused time against the frame's occupied voxels (5 steps).
  const double grid_voxels = double(GridSpec::coarse().numVoxels()) * 5.0;
  std::vector<double> pct, voxels, ms;
  for (int p : kOccupancyPcts) {
    const std::string name = "fusion/occupancy_pct/" + std::to_string(p);
    const double v = c(name, "frame_voxels"), t = c(name, "fused_p50_ms");
    if (v < 0 || t < 0) continue;
    voxels.push_back(v);
    pct.push_back(100.0 * v / grid_voxels);
    ms.push_back(t);
  }
  const LineFit by_pct = fitLine(pct, ms);
  const LineFit by_voxels = fitLine(voxels, ms);
  Figures f = {
      {"coarse_ms", coarse},
      {"coarse_mean_ms", c("fusion/fast/0", "fused_ms")},
      {"coarse_cleanup_ms", c("fusion/fast/0", "cleanup_ms")},
      {"coarse_wall_ms", coarse_wall},
      {"coarse_naive_ms", naive},
      {"ratio_vs_naive", naive > 0 && coarse_wall > 0 ? naive / coarse_wall : -1.0},
      {"coarse_into_0.2m_ms", c("fusion/fast/1", "fused_p50_ms")},
      {"fine_ms", fine},
      {"fine_mean_ms", c("fusion/fast/2", "fused_ms")},
      {"fine_prepare_ms", c("fusion/fast/2", "prepare_ms")},
      {"fine_apply_ms", c("fusion/fast/2", "apply_ms")},
      {"fine_wall_ms", wall("fusion/fast/2")},
      {"fine_map_reports", c("fusion/fast/2", "map_reports")},
      {"fine_naive_1step_ms", wall("fusion/naive/2/1")},
      {"sweep_into_default_ms", c("fusion/real_sized_sweep_into_default", "fused_ms")},
      {"first_frame_ms", first},
      {"first_frame_max_ms", c("fusion/first_frame_into_fresh_server", "first_max_ms")},
      {"first_frame_later_ms", later},
      {"first_frame_ratio_vs_later", first > 0 && later > 0 ? first / later : -1.0},
      {"slope_ms_per_1pct", by_pct.slope},
      {"intercept_ms", by_pct.intercept},
      {"slope_ms_per_100k_voxels", by_voxels.slope * 1e5},
      {"linear_r2", by_pct.r2},
      {"occupancy_points", double(ms.size())},
      {"target_coarse_20ms_met", double(coarse > 0 && coarse <= kTargetCoarseMs), true},
      {"target_fine_100ms_met", double(fine > 0 && fine <= kTargetFineMs), true},
      {"target_first_frame_100ms_met", double(first > 0 && first <= kTargetFirstFrameMs), true},
      {"target_linear_r2_0.98_met", double(ms.size() >= 3 && by_pct.r2 >= kTargetLinearR2), true},
  };
  for (size_t k = 0; k < ms.size(); ++k) {
    char key[64];
    std::snprintf(key, sizeof key, "occupancy_%.1fpct_ms", pct[k]);
    f.push_back({key, ms[k]});
  }
  return f;
}

void summary(const std::vector<RunResult>& runs, bool json) {
  const Figures f = figures(runs);
  if (json) {
    printFiguresJson(f);
    return;
  }
  auto v = [&](const std::string& key) {
    for (const Figure& x : f)
      if (x.key == key) return x.value;
    return -1.0;
  };
  auto met = [&](const std::string& key) { return v(key) != 0.0 ? "met" : "NOT met"; };
  std::printf(
      "\nsummary (same process; fused = prepare + apply, visible to queries; p50 over the run's frames):\n");
  if (v("coarse_ms") > 0 && v("coarse_naive_ms") > 0)
    std::printf(
        "  200x200x16 x 5 steps, native 0.512 m map: fused p50 %.2f ms (mean %.2f), then %.2f ms freeing the "
        "expired layer; %.2f ms/frame wall vs naive %.1f ms/frame -> %.0fx; target <= %.0f ms: %s\n",
        v("coarse_ms"), v("coarse_mean_ms"), v("coarse_cleanup_ms"), v("coarse_wall_ms"),
        v("coarse_naive_ms"), v("ratio_vs_naive"), kTargetCoarseMs, met("target_coarse_20ms_met"));
  if (v("sweep_into_default_ms") > 0 && v("coarse_ms") > 0)
    std::printf(
        "  real-sized coarse sweep x 5 steps into the default 0.2 m map: fused in %.1f ms = %.2fx the native "
        "coarse case; %.1f %% of the 500 ms between 2 Hz frames\n",
        v("sweep_into_default_ms"), v("sweep_into_default_ms") / v("coarse_ms"),
        100.0 * v("sweep_into_default_ms") / 500.0);
  if (v("first_frame_ms") > 0)
    std::printf(
        "  the first real-sized sweep into a fresh default server: fused in %.1f ms (p50 of %d servers, max "
        "%.1f) vs %.1f ms for its later frames: %.2fx; target <= %.0f ms: %s\n",
        v("first_frame_ms"), kFirstFrameServers, v("first_frame_max_ms"), v("first_frame_later_ms"),
        v("first_frame_ratio_vs_later"), kTargetFirstFrameMs, met("target_first_frame_100ms_met"));
  if (v("fine_ms") > 0)
    std::printf(
        "  512x512x40 x 5 steps (%.2g map reports): fused p50 %.1f ms (prepare %.1f + apply %.1f, wall "
        "%.1f); "
        "naive, 1 step: %.0f ms; target <= %.0f ms: %s\n",
        v("fine_map_reports"), v("fine_ms"), v("fine_prepare_ms"), v("fine_apply_ms"), v("fine_wall_ms"),
        v("fine_naive_1step_ms"), kTargetFineMs, met("target_fine_100ms_met"));
  if (v("occupancy_points") >= 2) {
    std::printf("  cost over occupancy (coarse native):");
    for (const Figure& x : f)
      if (x.key.rfind("occupancy_", 0) == 0 && x.key != "occupancy_points")
        std::printf(" %s %.2f;", x.key.c_str() + 10, x.value);
    std::printf(
        "\n    fit: %.3f ms per 1 %% occupied (%.3f ms per 100 k voxels) + %.2f ms, R^2 %.4f; linear "
        "(R^2 >= %.2f): %s\n",
        v("slope_ms_per_1pct"), v("slope_ms_per_100k_voxels"), v("intercept_ms"), v("linear_r2"),
        kTargetLinearR2, met("target_linear_r2_0.98_met"));
  }
}

SuiteRegistrar reg({"fusion",
                    "ms per frame of the fast fusion path vs a naive per-voxel OctoMap loop",
                    summary,
                    {},
                    {},
                    figures});

}  // namespace
}  // namespace occ4d::bench
