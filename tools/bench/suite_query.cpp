// occ4d-bench query: p50/p99 of a single-point occupancy query round trip over Cyclone DDS on
// loopback against a real occ4d-server process, beside the same query answered by the map
// in-process (the floor the DDS round trip adds to).

#include <algorithm>
#include <chrono>
#include <memory>

#include "bench_registry.hpp"
#include "bench_server.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::bench {
namespace {

constexpr int kDomain = 211;  // listed in tests/integration/test_domains.hpp
BenchServer g_server;
std::unique_ptr<client::Client> g_client;

bool startServer() {
  if (!g_server.start(kDomain)) return false;
  try {
    g_client = std::make_unique<client::Client>(g_server.options());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "query suite setup: %s\n", e.what());
    return false;
  }
  return true;
}

void stopServer() {
  g_client.reset();
  g_server.stop();
}

void recordPercentiles(benchmark::State& state, const std::vector<double>& us) {
  if (us.empty()) return;
  state.counters["p50_us"] = percentile(us, 0.5);
  state.counters["p99_us"] = percentile(us, 0.99);
}

void BM_RoundTrip(benchmark::State& state) {
  std::vector<double> us;
  const std::vector<Eigen::Vector3d> point = {{28.0, 0.0, -1.0}};
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto a = g_client->occupancy(point, {1.0, true, false});
    benchmark::DoNotOptimize(a);
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  recordPercentiles(state, us);
}

void BM_InProcess(benchmark::State& state) {
  server::TimeLayeredMap map(server::MapParams{});
  map.fuse(scene::BoxScene::demo().forecast(0.0, 6, 0.5, GridSpec::coarse(), "bench", 0));
  std::vector<double> us;
  const std::vector<Eigen::Vector3d> point = {{28.0, 0.0, -1.0}};
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto a = map.query(point, 1.0);
    benchmark::DoNotOptimize(a);
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  recordPercentiles(state, us);
}

BENCHMARK(BM_RoundTrip)->Name("query/dds_round_trip")->Iterations(5000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_InProcess)->Name("query/in_process_map")->Iterations(5000)->Unit(benchmark::kMicrosecond);

void summary(const std::vector<RunResult>& runs, bool json) {
  const RunResult* rt = findRun(runs, "query/dds_round_trip");
  const RunResult* ip = findRun(runs, "query/in_process_map");
  if (!rt || !ip) return;
  const double p50 = rt->counters.at("p50_us"), p99 = rt->counters.at("p99_us");
  const double ratio = p50 / std::max(1e-3, ip->counters.at("p50_us"));
  if (json) {
    std::printf(
        "{\"summary\": {\"dds_p50_us\": %.1f, \"dds_p99_us\": %.1f, \"in_process_p50_us\": %.2f, "
        "\"target_p50_150us_met\": %s}}\n",
        p50, p99, ip->counters.at("p50_us"), p50 <= 150 ? "true" : "false");
    return;
  }
  std::printf(
      "\nsummary (same run): single-point query over DDS p50 %.1f us, p99 %.1f us; in-process map p50 %.2f "
      "us "
      "(DDS round trip = %.0fx); target p50 <= 150 us: %s\n",
      p50, p99, ip->counters.at("p50_us"), ratio, p50 <= 150 ? "met" : "NOT met");
}

SuiteRegistrar reg({"query", "single-point query round trip over DDS (p50/p99) vs in-process", summary,
                    startServer, stopServer});

}  // namespace
}  // namespace occ4d::bench
