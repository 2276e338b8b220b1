// occ4d-bench forecast: the kinematic forecaster on a synthetic street scene (a few dozen moving
// cars, cyclists and pedestrians, one turning, plus ground, buildings and trees, ~5% of the grid
// occupied), 3 history frames (h = 2) with backward centripetal flow, 4 future steps, one thread.
// Targets (issue 4): 200x200x16 x 4 steps <= 10 ms, 512x512x40 x 4 steps <= 100 ms.
// The static baseline (present repeated) runs beside it: the cost of just writing the output.
// The learned forecaster (OpenCV dnn, one thread; its network runs on the coarse grid only)
// runs on the same scene, beside the kinematic one: target (issue 13) 200x200x16 x 4 <= 50 ms.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>

#include "bench_registry.hpp"
#include "occ4d/forecast/ego_windows.hpp"
#include "occ4d/forecast/kinematic.hpp"
#include "occ4d/forecast/learned.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::bench {
namespace {

struct SceneBox {
  int cls;
  Eigen::Vector2d c;     // world centre at t = 0
  double yaw;            // world heading at t = 0
  Eigen::Vector3d size;  // l, w, h
  double z_min;
  double speed = 0.0;     // m/s along the heading
  double yaw_rate = 0.0;  // rad/s
  // Pose at time t on its constant-turn-rate path.
  void at(double t, Eigen::Vector2d& centre, double& heading) const {
    const double a = yaw_rate * t;
    Eigen::Vector2d local = std::abs(yaw_rate) < 1e-9 ? Eigen::Vector2d(speed * t, 0.0)
                                                      : Eigen::Vector2d(speed * std::sin(a) / yaw_rate,
                                                                        speed * (1 - std::cos(a)) / yaw_rate);
    centre = c + Eigen::Rotation2Dd(yaw) * local;
    heading = yaw + a;
  }
};

struct Scene {
  std::vector<SceneBox> statics, movers;
  double ego_speed = 8.0;
};

Scene makeScene() {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scene s;
  // Buildings and trees along a straight street (x axis), beyond the sidewalks (|y| > 9 m).
  for (int i = 0; i < 14; ++i) {
    const double side = i % 2 ? 1.0 : -1.0;
    s.statics.push_back({15,
                         {-48.0 + 7.5 * i, side * (15.0 + 4.0 * u(rng))},
                         0.0,
                         {5.0 + 2.0 * u(rng), 5.0 + 2.0 * u(rng), 4.0 + 3.0 * u(rng)},
                         -1.8});
  }
  for (int i = 0; i < 24; ++i) {
    const double side = i % 2 ? 1.0 : -1.0;
    s.statics.push_back({16, {-48.0 + 4.2 * i, side * (10.5 + u(rng))}, 0.0, {1.6, 1.6, 3.5}, -1.8});
  }
  for (int i = 0; i < 8; ++i)  // barriers / cones on the kerb
    s.statics.push_back(
        {i % 2 ? 1 : 8, {-40.0 + 11.0 * i, (i % 4 < 2 ? 1.0 : -1.0) * 6.3}, 0.0, {0.8, 0.4, 0.8}, -1.8});
  // Moving objects: cars in four lanes both ways, a few trucks, one car turning off, cyclists,
  // pedestrians on the sidewalks and crossing.
  for (int i = 0; i < 20; ++i) {
    const int lane = i % 4;
    const double y = -4.5 + 3.0 * lane;
    const double dir = lane < 2 ? 1.0 : -1.0;
    const bool truck = i % 7 == 3;
    s.movers.push_back({truck ? 10 : 4,
                        {-45.0 + 4.7 * i + 2.0 * u(rng), y},
                        dir > 0 ? 0.0 : M_PI,
                        truck ? Eigen::Vector3d(8.0, 2.5, 3.0) : Eigen::Vector3d(4.4, 1.8, 1.6),
                        -1.6,
                        6.0 + 8.0 * u(rng),
                        0.0});
  }
  s.movers.push_back({4, {12.0, -1.5}, 0.0, {4.4, 1.8, 1.6}, -1.6, 6.0, 0.3});  // turning left
  for (int i = 0; i < 4; ++i)
    s.movers.push_back({2,
                        {-30.0 + 17.0 * i, i % 2 ? 7.0 : -7.0},
                        i % 2 ? M_PI : 0.0,
                        {1.8, 0.6, 1.6},
                        -1.6,
                        4.0 + 2.0 * u(rng),
                        0.0});
  for (int i = 0; i < 14; ++i) {
    const bool crossing = i < 4;
    const double x = crossing ? 20.0 + 1.2 * i : -40.0 + 6.0 * i;
    const double y = crossing ? -7.0 : (i % 2 ? 7.5 : -7.5);
    const double heading = crossing ? M_PI / 2 : (i % 2 ? M_PI : 0.0);
    s.movers.push_back({7, {x, y}, heading, {0.6, 0.6, 1.8}, -1.6, 1.0 + 0.8 * u(rng), 0.0});
  }
  return s;
}

// Voxelises the scene at time t as seen from the ego at that time; flow to each mover's centre
// at t - dt (Cam4DOcc backward centripetal flow), ground as one layer with road/sidewalk/terrain.
ObservedFrame observe(const Scene& s, const GridSpec& g, double t, double dt) {
  ObservedFrame f;
  f.grid = g;
  f.stamp = 1000.0 + t;
  f.T_world_ego = Eigen::Isometry3d::Identity();
  f.T_world_ego.translation() = Eigen::Vector3d(s.ego_speed * t, 0.0, 0.0);
  std::vector<uint8_t> taken(size_t(g.numVoxels()), 0);
  auto put = [&](const Eigen::Vector3i& c, uint8_t cls, const Eigen::Vector3f& flow) {
    const uint32_t idx = g.linearIndex(c);
    if (taken[idx]) return;
    taken[idx] = 1;
    f.occupancy.voxels.push_back({idx, cls, 1.0f, flow});
  };
  const Eigen::Vector3d ego = f.T_world_ego.translation();
  auto box = [&](const SceneBox& b, const Eigen::Vector2d& c, double yaw,
                 const Eigen::Vector3f* prev_centre_ego) {
    const Eigen::Vector3d c_ego(c.x() - ego.x(), c.y() - ego.y(), b.z_min + 0.5 * b.size.z());
    const double r = 0.5 * std::hypot(b.size.x(), b.size.y());
    const Eigen::Vector3i lo = g.cellOf((c_ego - Eigen::Vector3d(r, r, 0.5 * b.size.z())).cast<float>());
    const Eigen::Vector3i hi = g.cellOf((c_ego + Eigen::Vector3d(r, r, 0.5 * b.size.z())).cast<float>());
    const Eigen::Rotation2Dd to_box(-yaw);
    for (int ix = std::max(0, lo.x()); ix <= std::min(g.dims.x() - 1, hi.x()); ++ix)
      for (int iy = std::max(0, lo.y()); iy <= std::min(g.dims.y() - 1, hi.y()); ++iy)
        for (int iz = std::max(0, lo.z()); iz <= std::min(g.dims.z() - 1, hi.z()); ++iz) {
          const Eigen::Vector3f p = g.centerOfCell({ix, iy, iz});
          const Eigen::Vector2d d = to_box * (p.head<2>().cast<double>() - c_ego.head<2>());
          if (std::abs(d.x()) > 0.5 * b.size.x() || std::abs(d.y()) > 0.5 * b.size.y()) continue;
          if (p.z() < b.z_min || p.z() > b.z_min + b.size.z()) continue;
          put({ix, iy, iz}, uint8_t(b.cls),
              prev_centre_ego ? Eigen::Vector3f(*prev_centre_ego - p) : Eigen::Vector3f::Zero());
        }
  };
  for (const SceneBox& b : s.movers) {
    Eigen::Vector2d c, cp;
    double yaw, yawp;
    b.at(t, c, yaw);
    b.at(t - dt, cp, yawp);
    const Eigen::Vector3f prev(float(cp.x() - ego.x()), float(cp.y() - ego.y()),
                               float(b.z_min + 0.5 * b.size.z()));
    box(b, c, yaw, &prev);
  }
  for (const SceneBox& b : s.statics) box(b, b.c, b.yaw, nullptr);
  // Ground: one layer at z ~ -1.9 m within the sensor's 40 m range.
  const int iz = g.cellOf(Eigen::Vector3f(0.0f, 0.0f, -1.9f)).z();
  for (int ix = 0; ix < g.dims.x(); ++ix)
    for (int iy = 0; iy < g.dims.y(); ++iy) {
      const Eigen::Vector3f p = g.centerOfCell({ix, iy, iz});
      if (p.head<2>().norm() > 40.0f) continue;
      const double y_world = p.y() + ego.y();
      const uint8_t cls = std::abs(y_world) < 6.0 ? 11 : (std::abs(y_world) < 9.0 ? 13 : 14);
      put({ix, iy, iz}, cls, Eigen::Vector3f::Zero());
    }
  return f;
}

struct Fixture {
  GridSpec grid;
  std::vector<ObservedFrame> history;
  double occupied_fraction = 0.0;
  size_t movable_voxels = 0;
};

const Fixture& fixture(bool fine) {
  static std::unique_ptr<Fixture> f[2];
  auto& slot = f[fine ? 1 : 0];
  if (!slot) {
    slot = std::make_unique<Fixture>();
    slot->grid = fine ? GridSpec::fine() : GridSpec::coarse();
    const Scene scene = makeScene();
    for (int k = -2; k <= 0; ++k) slot->history.push_back(observe(scene, slot->grid, 0.5 * k, 0.5));
    const auto& present = slot->history.back().occupancy.voxels;
    slot->occupied_fraction = double(present.size()) / double(slot->grid.numVoxels());
    for (const auto& v : present) slot->movable_voxels += isMovableClass(v.cls) ? 1 : 0;
  }
  return *slot;
}

void runForecaster(benchmark::State& state, const forecast::Forecaster& fc, bool fine) {
  const Fixture& fx = fixture(fine);
  ActionCondition action;
  action.velocity = Eigen::Vector2d(8.0, 0.0);
  forecast::ForecastResult r;
  for (auto _ : state) {
    const forecast::Status st = fc.forecast(fx.history, action, forecast::Horizon{4, 0.5}, fx.grid, r);
    if (!st.ok()) {
      state.SkipWithError(st.message.c_str());
      return;
    }
    benchmark::DoNotOptimize(r.frame.steps.data());
  }
  state.counters["occupied_pct"] = 100.0 * fx.occupied_fraction;
  state.counters["voxels_in"] = double(fx.history.back().occupancy.voxels.size());
  state.counters["movable_in"] = double(fx.movable_voxels);
  state.counters["voxels_out"] = double(r.frame.totalVoxels());
  state.counters["instances"] = double(r.instances.size());
}

void BM_Kinematic(benchmark::State& state) {
  static const forecast::KinematicForecaster fc;
  runForecaster(state, fc, state.range(0) != 0);
}
void BM_Static(benchmark::State& state) {
  static const forecast::StaticForecaster fc;
  runForecaster(state, fc, state.range(0) != 0);
}
void BM_Learned(benchmark::State& state) {
  static const StatusOr<std::unique_ptr<forecast::Forecaster>> fc = forecast::makeBuiltInLearnedForecaster();
  if (!fc.ok()) {
    state.SkipWithError(("learned forecaster: " + fc.status().message).c_str());
    return;
  }
  runForecaster(state, **fc, false);
}
void BM_EgoWindows(benchmark::State& state) {
  const Fixture& fx = fixture(state.range(0) != 0);
  forecast::KinematicForecaster fc;
  ActionCondition action;
  action.command = Command::kLeft;
  forecast::ForecastResult r;
  if (!fc.forecast(fx.history, action, forecast::Horizon{4, 0.5}, fx.grid, r).ok()) {
    state.SkipWithError("forecast failed");
    return;
  }
  for (auto _ : state) {
    auto w = forecast::egoWindows(r, fx.grid);
    benchmark::DoNotOptimize(w.data());
  }
}

BENCHMARK(BM_Kinematic)->Name("forecast/kinematic/coarse")->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Kinematic)->Name("forecast/kinematic/fine")->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Static)->Name("forecast/static/coarse")->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Static)->Name("forecast/static/fine")->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Learned)->Name("forecast/learned/coarse")->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EgoWindows)->Name("forecast/ego_windows/coarse")->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EgoWindows)->Name("forecast/ego_windows/fine")->Arg(1)->Unit(benchmark::kMillisecond);

// Judged on CPU time: the targets are for one core, and the benchmark runs on one thread, so its
// CPU time is that core's work; wall time is printed beside it because on a shared machine it
// also counts the time the thread waited for a core (see the load average in the header).
void summary(const std::vector<RunResult>& runs, bool json) {
  struct Target {
    const char* run;
    const char* baseline;
    const char* label;
    double limit_ms;
  };
  const Target targets[] = {
      {"forecast/kinematic/coarse/0", "forecast/static/coarse/0", "200x200x16 x 4 steps", 10.0},
      {"forecast/kinematic/fine/1", "forecast/static/fine/1", "512x512x40 x 4 steps", 100.0},
      {"forecast/learned/coarse/0", "forecast/kinematic/coarse/0", "learned 200x200x16 x 4", 50.0}};
  if (json) std::printf("{\"forecast_summary\": [");
  bool first = true;
  for (const Target& t : targets) {
    const RunResult* r = findRun(runs, t.run);
    if (!r) continue;
    const RunResult* s = findRun(runs, t.baseline);
    const double occ = r->counters.count("occupied_pct") ? r->counters.at("occupied_pct") : 0.0;
    const bool pass = r->cpu_time_ms <= t.limit_ms;
    if (json) {
      std::printf(
          "%s{\"case\": \"%s\", \"cpu_ms\": %.3f, \"wall_ms\": %.3f, \"target_ms\": %.1f, \"pass\": %s, "
          "\"occupied_pct\": %.2f, \"static_baseline_cpu_ms\": %.3f}",
          first ? "" : ", ", t.label, r->cpu_time_ms, r->real_time_ms, t.limit_ms, pass ? "true" : "false",
          occ, s ? s->cpu_time_ms : -1.0);
    } else {
      std::printf("forecast %-22s cpu %7.2f ms (target <= %5.1f ms: %s), wall %7.2f ms, %.1f%% occupied",
                  t.label, r->cpu_time_ms, t.limit_ms, pass ? "PASS" : "FAIL", r->real_time_ms, occ);
      if (s)
        std::printf(
            "; %s cpu %.2f ms (%.1fx)",
            std::string(t.baseline).find("static") != std::string::npos ? "static baseline" : "kinematic",
            s->cpu_time_ms, r->cpu_time_ms / std::max(s->cpu_time_ms, 1e-9));
      std::printf("\n");
    }
    first = false;
  }
  if (json) std::printf("]}\n");
}

const SuiteRegistrar registrar(Suite{
    "forecast",
    "kinematic forecaster vs targets (200x200x16 <= 10 ms, 512x512x40 <= 100 ms, 4 steps); learned <= 50 ms",
    summary, nullptr, nullptr, nullptr});

}  // namespace
}  // namespace occ4d::bench
