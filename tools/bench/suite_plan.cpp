// occ4d-bench plan: model-level planner speed on realistic synthetic BEV scenes (a road with a
// crossing street, 12 moving cars with forecast halos, buildings), 200 x 200 at 0.5 m, 6 layers.
// The target (issue 5): 1800 candidates x 6 steps planned in <= 5 ms p50 on one core, counted
// from the BEV layers (cost-map build + sampling + costing + top-k evaluation).
//
// Then the service: a real occ4d-server process (plan_threads = 2, the machine's cores) with the
// demo scene fused, 16 client threads each with its own DDS participant planning back to back,
// and one more client timing single-point occupancy queries meanwhile, beside the same queries
// on the idle server in the same run. Target: >= 200 plans/s.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <memory>
#include <thread>
#include <vector>

#include "bench_registry.hpp"
#include "bench_server.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/planner/synthetic.hpp"

namespace occ4d::bench {
namespace {

constexpr double kTargetP50Ms = 5.0;
constexpr double kTargetPlansPerS = 200.0;
constexpr int kDomain = 212;  // listed in tests/integration/test_domains.hpp
constexpr int kPlanClients = 16;
constexpr double kLoadSeconds = 6.0;
BenchServer g_server;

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
    if (!r.status.ok()) state.SkipWithError(r.status.message.c_str());
    evaluated = r.candidates_evaluated;
    benchmark::DoNotOptimize(r.best.cost);
  });
  state.counters["candidates"] = double(evaluated);
}

void planForward(benchmark::State& state) {
  const planner::Planner p;
  timed(state, [&](size_t i) {
    const auto r = p.plan(scenes()[i % scenes().size()].scene, requestFor(i, Command::kForward));
    if (!r.status.ok()) state.SkipWithError(r.status.message.c_str());
    benchmark::DoNotOptimize(r.best.cost);
  });
}

void planPrepared(benchmark::State& state) {
  const planner::Planner p;
  std::vector<planner::CostMaps> maps;
  for (const auto& s : scenes()) maps.push_back(*p.prepare(s.scene));
  timed(state, [&](size_t i) {
    const auto r = p.plan(maps[i % maps.size()], requestFor(i, std::nullopt));
    benchmark::DoNotOptimize(r.best.cost);
  });
}

void buildMaps(benchmark::State& state) {
  const planner::Planner p;
  timed(state, [&](size_t i) {
    auto m = p.prepare(scenes()[i % scenes().size()].scene);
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

/// Single-point occupancy query round trips (us) until `stop` (or `count` of them when stop is null).
std::vector<double> queryLatencies(client::Client& c, const std::atomic<bool>* stop, size_t count) {
  std::vector<double> us;
  const std::vector<Eigen::Vector3d> point = {{28.0, 0.0, -1.0}};
  while (stop ? !stop->load() : us.size() < count) {
    const auto t0 = std::chrono::steady_clock::now();
    auto a = c.occupancy(point, {1.0, true, false});
    benchmark::DoNotOptimize(a);
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  return us;
}

void planOverDds(benchmark::State& state) {
  for (auto _ : state) {
    client::Client query_client(g_server.options());
    const std::vector<double> idle = queryLatencies(query_client, nullptr, 2000);

    std::vector<std::unique_ptr<client::Client>> planners;
    for (int i = 0; i < kPlanClients; ++i)
      planners.push_back(std::make_unique<client::Client>(g_server.options()));
    client::PlanRequest request;
    request.ego.speed = 8.0;
    request.top_k = 3;
    planners[0]->plan(request);  // the first plan builds the server's cost maps for this map version

    std::atomic<bool> stop{false};
    std::atomic<size_t> failures{0};
    std::vector<std::vector<double>> rtt_ms(kPlanClients), server_ms(kPlanClients);
    std::vector<std::thread> threads;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < kPlanClients; ++i)
      threads.emplace_back([&, i] {
        client::PlanRequest r = request;
        r.ego.speed = 4.0 + double(i % 5) * 2.0;
        r.command = client::PlanCommand(int8_t(i % 4) - 1);
        while (!stop.load()) {
          const auto s0 = std::chrono::steady_clock::now();
          try {
            const client::PlanAnswer a = planners[size_t(i)]->plan(r);
            rtt_ms[size_t(i)].push_back(
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s0).count());
            server_ms[size_t(i)].push_back(a.plan_ms);
          } catch (const std::exception&) {
            ++failures;
          }
        }
      });
    std::vector<double> loaded;
    std::thread querier([&] { loaded = queryLatencies(query_client, &stop, 0); });
    std::this_thread::sleep_for(std::chrono::duration<double>(kLoadSeconds));
    stop = true;
    for (auto& t : threads) t.join();
    querier.join();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    std::vector<double> all_rtt, all_server;
    for (int i = 0; i < kPlanClients; ++i) {
      all_rtt.insert(all_rtt.end(), rtt_ms[size_t(i)].begin(), rtt_ms[size_t(i)].end());
      all_server.insert(all_server.end(), server_ms[size_t(i)].begin(), server_ms[size_t(i)].end());
    }
    state.counters["plans_per_s"] = double(all_rtt.size()) / seconds;
    state.counters["plan_rtt_p50_ms"] = percentile(all_rtt, 0.5);
    state.counters["plan_rtt_p99_ms"] = percentile(all_rtt, 0.99);
    state.counters["server_plan_p50_ms"] = percentile(all_server, 0.5);
    state.counters["query_idle_p50_us"] = percentile(idle, 0.5);
    state.counters["query_idle_p99_us"] = percentile(idle, 0.99);
    state.counters["query_loaded_p50_us"] = percentile(loaded, 0.5);
    state.counters["query_loaded_p99_us"] = percentile(loaded, 0.99);
    state.counters["failures"] = double(failures.load());
  }
}

BENCHMARK(planOverDds)->Name("plan/dds_16_clients")->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

BENCHMARK(planAll)->Name("plan/all_1800x6")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(planForward)->Name("plan/forward_600x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(planPrepared)->Name("plan/prepared_maps_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(buildMaps)->Name("plan/build_cost_maps_6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(sample)->Name("plan/sample_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);

Figures figures(const std::vector<RunResult>& runs) {
  auto c = [&](const char* name, const char* key) { return counterOf(runs, name, key); };
  const char* dds = "plan/dds_16_clients";
  const double cpu = c("plan/all_1800x6", "cpu_p50_ms"), per_s = c(dds, "plans_per_s");
  return {
      {"p50_ms", cpu},  // CPU time of one thread: "on one core" on a shared machine
      {"wall_p50_ms", c("plan/all_1800x6", "p50_ms")},
      {"prepared_p50_ms", c("plan/prepared_maps_1800x6", "cpu_p50_ms")},
      {"build_cost_maps_p50_ms", c("plan/build_cost_maps_6", "cpu_p50_ms")},
      {"per_s_16_clients", per_s},
      {"dds_rtt_p50_ms", c(dds, "plan_rtt_p50_ms")},
      {"dds_rtt_p99_ms", c(dds, "plan_rtt_p99_ms")},
      {"server_plan_p50_ms", c(dds, "server_plan_p50_ms")},
      {"query_idle_p99_us", c(dds, "query_idle_p99_us")},
      {"query_while_planning_p99_us", c(dds, "query_loaded_p99_us")},
      {"failures", c(dds, "failures")},
      {"target_p50_5ms_met", double(cpu >= 0 && cpu <= kTargetP50Ms), true},
      {"target_200_per_s_met", double(per_s >= kTargetPlansPerS && c(dds, "failures") == 0), true},
  };
}

void summary(const std::vector<RunResult>& runs, bool json) {
  auto counter = [&](const char* name, const char* key) {
    const RunResult* r = findRun(runs, name);
    return r && r->counters.count(key) ? r->counters.at(key) : -1.0;
  };
  const double wall = counter("plan/all_1800x6", "p50_ms"), cpu = counter("plan/all_1800x6", "cpu_p50_ms");
  if (wall < 0) return;
  const char* dds = "plan/dds_16_clients";
  const double plans_per_s = counter(dds, "plans_per_s");
  const bool dds_pass = plans_per_s >= kTargetPlansPerS && counter(dds, "failures") == 0;
  // The target is for one core: judged on the thread's CPU time (equal to wall time on an idle
  // machine; on a shared one wall time adds the wait for a core).
  const bool pass = cpu >= 0 && cpu <= kTargetP50Ms;
  if (json) {
    std::printf(
        "{\"suite\":\"plan\",\"plan_1800x6_p50_ms\":%.4f,\"plan_1800x6_cpu_p50_ms\":%.4f,\"target_p50_ms\":%."
        "1f,"
        "\"pass\":%s,\"forward_600x6_cpu_p50_ms\":%.4f,\"prepared_1800x6_cpu_p50_ms\":%.4f,"
        "\"build_maps_cpu_p50_ms\":%.4f,\"sample_cpu_p50_ms\":%.4f,\"dds_16_clients_plans_per_s\":%.1f,"
        "\"dds_plan_rtt_p50_ms\":%.2f,\"dds_plan_rtt_p99_ms\":%.2f,\"query_idle_p99_us\":%.1f,"
        "\"query_while_planning_p50_us\":%.1f,\"query_while_planning_p99_us\":%.1f,\"dds_target_met\":%s}\n",
        wall, cpu, kTargetP50Ms, pass ? "true" : "false", counter("plan/forward_600x6", "cpu_p50_ms"),
        counter("plan/prepared_maps_1800x6", "cpu_p50_ms"), counter("plan/build_cost_maps_6", "cpu_p50_ms"),
        counter("plan/sample_1800x6", "cpu_p50_ms"), plans_per_s, counter(dds, "plan_rtt_p50_ms"),
        counter(dds, "plan_rtt_p99_ms"), counter(dds, "query_idle_p99_us"),
        counter(dds, "query_loaded_p50_us"), counter(dds, "query_loaded_p99_us"),
        dds_pass ? "true" : "false");
    return;
  }
  std::printf(
      "\nplan summary (one thread, synthetic 200x200 BEV at 0.5 m, 6 layers; p50 of per-call times)\n");
  std::printf(
      "  plan 1800 candidates x 6 steps from BEV layers: CPU p50 %.3f ms (wall p50 %.3f ms), target <= %.1f "
      "ms: %s\n",
      cpu, wall, kTargetP50Ms, pass ? "PASS" : "FAIL");
  std::printf("    of which: cost-map build CPU p50 %.3f ms, sampling CPU p50 %.3f ms\n",
              counter("plan/build_cost_maps_6", "cpu_p50_ms"), counter("plan/sample_1800x6", "cpu_p50_ms"));
  std::printf("  plan on prepared cost maps (server cache): CPU p50 %.3f ms (wall %.3f ms)\n",
              counter("plan/prepared_maps_1800x6", "cpu_p50_ms"),
              counter("plan/prepared_maps_1800x6", "p50_ms"));
  std::printf("  plan with a command (the 600 of its third): CPU p50 %.3f ms (wall %.3f ms)\n",
              counter("plan/forward_600x6", "cpu_p50_ms"), counter("plan/forward_600x6", "p50_ms"));
  if (plans_per_s >= 0) {
    std::printf("\nplan service (occ4d-server process, plan_threads 2, %d clients over DDS for %.0f s)\n",
                kPlanClients, kLoadSeconds);
    std::printf(
        "  %.0f plans/s, target >= %.0f: %s; round trip p50 %.2f ms p99 %.2f ms (server plan p50 %.2f ms); "
        "failures %.0f\n",
        plans_per_s, kTargetPlansPerS, dds_pass ? "PASS" : "FAIL", counter(dds, "plan_rtt_p50_ms"),
        counter(dds, "plan_rtt_p99_ms"), counter(dds, "server_plan_p50_ms"), counter(dds, "failures"));
    std::printf(
        "  single-point occupancy query while planning: p50 %.0f us p99 %.0f us; idle server (same run): "
        "p50 %.0f us p99 %.0f us\n",
        counter(dds, "query_loaded_p50_us"), counter(dds, "query_loaded_p99_us"),
        counter(dds, "query_idle_p50_us"), counter(dds, "query_idle_p99_us"));
  }
}

const SuiteRegistrar kPlanSuite(
    {"plan",
     "planner: 1800 candidates x 6 steps, p50 vs the 5 ms target; plans/s with 16 DDS "
     "clients vs 200, query p99 while planning",
     summary,
     [] {
       return g_server.start(kDomain, {"--set", "plan_threads=2"});
     },
     [] { g_server.stop(); }, figures});

}  // namespace
}  // namespace occ4d::bench
