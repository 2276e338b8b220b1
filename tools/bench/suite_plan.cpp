// occ4d-bench plan: model-level planner speed on realistic synthetic BEV scenes (a road with a
// crossing street, 12 moving cars with forecast halos, buildings), 200 x 200 at 0.5 m, 6 layers.
// The target (issue 5): 1800 candidates x 6 steps planned in <= 5 ms p50 on one core, counted
// from the BEV layers (cost-map build + sampling + costing + top-k evaluation).

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <vector>

#include "bench_registry.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/planner/synthetic.hpp"

namespace occ4d::bench {
namespace {

constexpr double kTargetP50Ms = 5.0;

const std::vector<planner::SyntheticScene>& scenes() {
  static const std::vector<planner::SyntheticScene> s = [] {
    std::vector<planner::SyntheticScene> v;
    for (uint64_t seed = 1; seed <= 8; ++seed) {
      planner::SyntheticSceneSpec spec;
      spec.seed = seed;
      v.push_back(planner::makeSyntheticScene(spec));
    }
    return v;
  }();
  return s;
}

planner::PlanRequest requestFor(size_t i, std::optional<Command> command) {
  planner::PlanRequest r;
  r.ego.speed = 3.0 + double(i % 5) * 2.5;  // 3 .. 13 m/s
  r.ego.curvature = (double(i % 3) - 1.0) * 0.01;
  r.command = command;
  return r;
}

double threadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

// Times every iteration so the summary can report medians, not just means: wall time, and the
// thread's CPU time, which is what "on one core" means when the machine is shared (wall time then
// includes waiting for a core).
template <typename F>
void timed(benchmark::State& state, F&& body) {
  std::vector<double> wall, cpu;
  size_t i = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = threadCpuMs();
    body(i++);
    cpu.push_back(threadCpuMs() - c0);
    wall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  if (!wall.empty()) {
    state.counters["p50_ms"] = wall[wall.size() / 2];
    state.counters["p90_ms"] = wall[std::min(wall.size() - 1, wall.size() * 9 / 10)];
    state.counters["cpu_p50_ms"] = cpu[cpu.size() / 2];
  }
}

void planAll(benchmark::State& state) {
  const planner::Planner p;
  size_t evaluated = 0;
  timed(state, [&](size_t i) {
    const auto r = p.plan(scenes()[i % scenes().size()].scene, requestFor(i, std::nullopt));
    if (!r.ok) state.SkipWithError(r.error.c_str());
    evaluated = r.candidates_evaluated;
    benchmark::DoNotOptimize(r.best.cost);
  });
  state.counters["candidates"] = double(evaluated);
}

void planForward(benchmark::State& state) {
  const planner::Planner p;
  timed(state, [&](size_t i) {
    const auto r = p.plan(scenes()[i % scenes().size()].scene, requestFor(i, Command::kForward));
    if (!r.ok) state.SkipWithError(r.error.c_str());
    benchmark::DoNotOptimize(r.best.cost);
  });
}

void planPrepared(benchmark::State& state) {
  const planner::Planner p;
  std::vector<planner::CostMaps> maps;
  for (const auto& s : scenes()) maps.push_back(*p.prepare(s.scene, nullptr));
  timed(state, [&](size_t i) {
    const auto r = p.plan(maps[i % maps.size()], requestFor(i, std::nullopt));
    benchmark::DoNotOptimize(r.best.cost);
  });
}

void buildMaps(benchmark::State& state) {
  const planner::Planner p;
  timed(state, [&](size_t i) {
    auto m = p.prepare(scenes()[i % scenes().size()].scene, nullptr);
    benchmark::DoNotOptimize(m);
  });
}

void sample(benchmark::State& state) {
  const planner::PlannerParams params;
  const std::vector<double> times = {0.5, 1.0, 1.5, 2.0, 2.5, 3.0};
  timed(state, [&](size_t i) {
    auto c = planner::sampleCandidates(requestFor(i, std::nullopt).ego, times, params, params.seed);
    benchmark::DoNotOptimize(c);
  });
}

BENCHMARK(planAll)->Name("plan/all_1800x6")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(planForward)->Name("plan/forward_600x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(planPrepared)->Name("plan/prepared_maps_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(buildMaps)->Name("plan/build_cost_maps_6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(sample)->Name("plan/sample_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);

void summary(const std::vector<RunResult>& runs, bool json) {
  auto counter = [&](const char* name, const char* key) {
    const RunResult* r = findRun(runs, name);
    return r && r->counters.count(key) ? r->counters.at(key) : -1.0;
  };
  const double wall = counter("plan/all_1800x6", "p50_ms"), cpu = counter("plan/all_1800x6", "cpu_p50_ms");
  if (wall < 0) return;
  // The target is for one core: judged on the thread's CPU time (equal to wall time on an idle
  // machine; on a shared one wall time adds the wait for a core).
  const bool pass = cpu >= 0 && cpu <= kTargetP50Ms;
  if (json) {
    std::printf(
        "{\"suite\":\"plan\",\"plan_1800x6_p50_ms\":%.4f,\"plan_1800x6_cpu_p50_ms\":%.4f,\"target_p50_ms\":%.1f,"
        "\"pass\":%s,\"forward_600x6_cpu_p50_ms\":%.4f,\"prepared_1800x6_cpu_p50_ms\":%.4f,"
        "\"build_maps_cpu_p50_ms\":%.4f,\"sample_cpu_p50_ms\":%.4f}\n",
        wall, cpu, kTargetP50Ms, pass ? "true" : "false", counter("plan/forward_600x6", "cpu_p50_ms"),
        counter("plan/prepared_maps_1800x6", "cpu_p50_ms"), counter("plan/build_cost_maps_6", "cpu_p50_ms"),
        counter("plan/sample_1800x6", "cpu_p50_ms"));
    return;
  }
  std::printf("\nplan summary (one thread, synthetic 200x200 BEV at 0.5 m, 6 layers; p50 of per-call times)\n");
  std::printf("  plan 1800 candidates x 6 steps from BEV layers: CPU p50 %.3f ms (wall p50 %.3f ms), target <= %.1f ms: %s\n",
              cpu, wall, kTargetP50Ms, pass ? "PASS" : "FAIL");
  std::printf("    of which: cost-map build CPU p50 %.3f ms, sampling CPU p50 %.3f ms\n",
              counter("plan/build_cost_maps_6", "cpu_p50_ms"), counter("plan/sample_1800x6", "cpu_p50_ms"));
  std::printf("  plan on prepared cost maps (server cache): CPU p50 %.3f ms (wall %.3f ms)\n",
              counter("plan/prepared_maps_1800x6", "cpu_p50_ms"), counter("plan/prepared_maps_1800x6", "p50_ms"));
  std::printf("  plan with a command (the 600 of its third): CPU p50 %.3f ms (wall %.3f ms)\n",
              counter("plan/forward_600x6", "cpu_p50_ms"), counter("plan/forward_600x6", "p50_ms"));
}

const SuiteRegistrar kPlanSuite({"plan", "planner: 1800 candidates x 6 steps, p50 vs the 5 ms target", summary,
                                 nullptr, nullptr});

}  // namespace
}  // namespace occ4d::bench
