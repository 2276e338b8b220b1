// occ4d-bench plan: model-level planner speed on realistic synthetic BEV scenes (a road with a
// crossing street, 12 moving cars with forecast halos, buildings), 200 x 200 at 0.5 m, 6 layers.
// The target (issue 5): 1800 candidates x 6 steps planned in <= 5 ms p50 on one core, counted
// from the BEV layers (cost-map build + sampling + costing + top-k evaluation).

#include <algorithm>
#include <chrono>
#include <cstdio>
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

// Times every iteration so the summary can report the median, not just the mean.
template <typename F>
void timed(benchmark::State& state, F&& body) {
  std::vector<double> ms;
  size_t i = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    body(i++);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  if (!ms.empty()) {
    state.counters["p50_ms"] = ms[ms.size() / 2];
    state.counters["p90_ms"] = ms[std::min(ms.size() - 1, ms.size() * 9 / 10)];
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
  const RunResult* all = findRun(runs, "plan/all_1800x6");
  if (!all) return;
  auto p50 = [&](const char* name) {
    const RunResult* r = findRun(runs, name);
    return r && r->counters.count("p50_ms") ? r->counters.at("p50_ms") : -1.0;
  };
  const double v = p50("plan/all_1800x6");
  const bool pass = v >= 0 && v <= kTargetP50Ms;
  if (json) {
    std::printf(
        "{\"suite\":\"plan\",\"plan_1800x6_p50_ms\":%.4f,\"target_p50_ms\":%.1f,\"pass\":%s,"
        "\"forward_600x6_p50_ms\":%.4f,\"prepared_1800x6_p50_ms\":%.4f,\"build_maps_p50_ms\":%.4f,"
        "\"sample_p50_ms\":%.4f}\n",
        v, kTargetP50Ms, pass ? "true" : "false", p50("plan/forward_600x6"), p50("plan/prepared_maps_1800x6"),
        p50("plan/build_cost_maps_6"), p50("plan/sample_1800x6"));
    return;
  }
  std::printf("\nplan summary (one core, synthetic 200x200 BEV, 6 layers)\n");
  std::printf("  plan 1800 candidates x 6 steps from BEV layers: p50 %.3f ms  (target <= %.1f ms)  %s\n", v,
              kTargetP50Ms, pass ? "PASS" : "FAIL");
  std::printf("    of which: cost-map build p50 %.3f ms, sampling p50 %.3f ms\n", p50("plan/build_cost_maps_6"),
              p50("plan/sample_1800x6"));
  std::printf("  plan on prepared cost maps (server cache): p50 %.3f ms\n", p50("plan/prepared_maps_1800x6"));
  std::printf("  plan with a command (600 candidates): p50 %.3f ms\n", p50("plan/forward_600x6"));
}

const SuiteRegistrar kPlanSuite({"plan", "planner: 1800 candidates x 6 steps, p50 vs the 5 ms target", summary,
                                 nullptr, nullptr});

}  // namespace
}  // namespace occ4d::bench
