// occ4d-bench query: occupancy query round trips over Cyclone DDS on loopback against a real
// occ4d-server process (one point; 10 000 points), each beside its baselines in the same run:
// - a raw Cyclone ping-pong of the same payload with occ4d's transport config and QoS
//   (bench_raw_dds.hpp, keys raw_pingpong_*), alternated with the queries call by call so that
//   both see the same load;
// - Cyclone's own ddsperf ping/pong (bench_ddsperf.hpp, keys ddsperf_*: its printed half round
//   trip and the true one, twice that), in slices interleaved with slices of single-point queries;
// - the same queries answered by the map in-process (the floor of the server's own work).

#include <algorithm>
#include <chrono>
#include <memory>

#include "bench_ddsperf.hpp"
#include "bench_raw_dds.hpp"
#include "bench_registry.hpp"
#include "bench_server.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::bench {
namespace {

constexpr int kDomain = 211;         // listed in tests/integration/test_domains.hpp
constexpr int kRawDomain = 213;      // the raw ping-pong's, listed there too
constexpr int kDdsperfDomain = 138;  // ddsperf's ping and pong, listed there too
constexpr int kBatchSide = 100;      // the batch query: a 100 x 100 grid of points
constexpr size_t kBatch = size_t(kBatchSide) * kBatchSide;
constexpr double kTargetRatio = 1.5;    // single-point p50 <= 1.5x the baseline's round trip
constexpr double kTargetBatchMs = 1.0;  // a 10 000-point query <= 1 ms (issue 29)
constexpr int kDdsperfRounds = 4;       // slices of ddsperf ping, each followed by queries
constexpr double kDdsperfSeconds = 3.0;
constexpr int kQueriesPerRound = 1000;
BenchServer g_server;
std::unique_ptr<client::Client> g_client;
RawPingPong g_raw;
Ddsperf g_ddsperf;

const std::vector<Eigen::Vector3d>& singlePoint() {
  static const std::vector<Eigen::Vector3d> p = {{28.0, 0.0, -1.0}};
  return p;
}

/// 100 x 100 points 0.8 m apart over the demo scene (its cars, ground and free space), world frame.
const std::vector<Eigen::Vector3d>& batchPoints() {
  static const std::vector<Eigen::Vector3d> p = [] {
    std::vector<Eigen::Vector3d> v;
    v.reserve(kBatch);
    for (int i = 0; i < kBatchSide; ++i)
      for (int j = 0; j < kBatchSide; ++j) v.emplace_back(-40.0 + 0.8 * i, -40.0 + 0.8 * j, -1.0);
    return v;
  }();
  return p;
}

const client::QueryTime kWhen{1.0, true, false};

double queryUs(const std::vector<Eigen::Vector3d>& points) {
  const auto t0 = std::chrono::steady_clock::now();
  auto a = g_client->occupancy(points, kWhen);
  benchmark::DoNotOptimize(a);
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

bool startServer() {
  if (!g_server.start(kDomain)) return false;
  try {
    g_client = std::make_unique<client::Client>(g_server.options());
    // The first replies wait for the server's new writer to match this client's reader.
    for (int i = 0; i < 50; ++i) queryUs(singlePoint());
    for (int i = 0; i < 3; ++i) queryUs(batchPoints());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "query suite setup: %s\n", e.what());
    return false;
  }
  if (!g_raw.start(kRawDomain)) return false;
  // Not a failure: the suite reports its other figures, ddsperf's as absent (-1).
  if (!g_ddsperf.start(kDdsperfDomain))
    std::fprintf(stderr, "occ4d-bench query: %s\n", g_ddsperf.why().c_str());
  return true;
}

void stopServer() {
  g_ddsperf.stop();
  g_raw.stop();
  g_client.reset();
  g_server.stop();
}

/// Each iteration: one occ4d query and one raw ping-pong of the same size, in alternating order.
void alternate(benchmark::State& state, const std::vector<Eigen::Vector3d>& points) {
  std::vector<double> occ, raw;
  size_t i = 0, lost = 0;
  for (auto _ : state) {
    const bool raw_first = (i++ & 1u) != 0;
    if (raw_first) raw.push_back(g_raw.roundTripUs(points.size()));
    occ.push_back(queryUs(points));
    if (!raw_first) raw.push_back(g_raw.roundTripUs(points.size()));
    if (raw.back() < 0) {
      raw.pop_back();
      ++lost;
    }
  }
  state.counters["p50_us"] = percentile(occ, 0.5);
  state.counters["p99_us"] = percentile(occ, 0.99);
  state.counters["raw_p50_us"] = percentile(raw, 0.5);
  state.counters["raw_p99_us"] = percentile(raw, 0.99);
  state.counters["ratio_p50"] = percentile(occ, 0.5) / std::max(1e-3, percentile(raw, 0.5));
  state.counters["raw_lost"] = double(lost);
}

/// Rounds of one ddsperf ping slice and then kQueriesPerRound single-point queries: both see the
/// same load without sharing the CPU.
void BM_SingleVsDdsperf(benchmark::State& state) {
  std::vector<double> occ, half_p50, rtt_p50, rtt_p99;
  double pings = 0;
  for (auto _ : state) {
    for (int round = 0; round < kDdsperfRounds; ++round) {
      if (const auto d = g_ddsperf.ping(kDdsperfSeconds)) {
        half_p50.push_back(d->half_rtt_p50_us);
        rtt_p50.push_back(d->rtt_p50_us);
        rtt_p99.push_back(d->rtt_p99_us);
        pings += double(d->pings);
      }
      for (int i = 0; i < kQueriesPerRound; ++i) occ.push_back(queryUs(singlePoint()));
    }
  }
  if (rtt_p50.empty())
    std::fprintf(stderr, "occ4d-bench query: no ddsperf figures: %s\n", g_ddsperf.why().c_str());
  state.counters["p50_us"] = percentile(occ, 0.5);
  state.counters["ddsperf_half_rtt_p50_us"] = percentile(half_p50, 0.5);
  state.counters["ddsperf_rtt_p50_us"] = percentile(rtt_p50, 0.5);
  state.counters["ddsperf_rtt_p99_us"] = percentile(rtt_p99, 0.5);
  state.counters["ddsperf_pings"] = pings;
}

void BM_SingleVsRaw(benchmark::State& state) { alternate(state, singlePoint()); }
void BM_BatchVsRaw(benchmark::State& state) { alternate(state, batchPoints()); }

void inProcess(benchmark::State& state, const std::vector<Eigen::Vector3d>& points) {
  server::TimeLayeredMap map(server::MapParams{});
  map.fuse(scene::BoxScene::demo().forecast(0.0, 6, 0.5, GridSpec::coarse(), "bench", 0));
  std::vector<double> us;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    auto a = map.query(points, map.newestStamp() + kWhen.t);
    benchmark::DoNotOptimize(a);
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  state.counters["p50_us"] = percentile(us, 0.5);
  state.counters["p99_us"] = percentile(us, 0.99);
}

void BM_InProcess(benchmark::State& state) { inProcess(state, singlePoint()); }
void BM_InProcess10k(benchmark::State& state) { inProcess(state, batchPoints()); }

BENCHMARK(BM_SingleVsRaw)->Name("query/single_vs_raw")->Iterations(5000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BatchVsRaw)->Name("query/batch10k_vs_raw")->Iterations(300)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SingleVsDdsperf)->Name("query/single_vs_ddsperf")->Iterations(1)->Unit(benchmark::kSecond);
BENCHMARK(BM_InProcess)->Name("query/in_process_map")->Iterations(5000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_InProcess10k)->Name("query/in_process_10k")->Iterations(300)->Unit(benchmark::kMicrosecond);

/// a / b, or -1 when either is absent.
double ratioOf(double a, double b) { return a > 0 && b > 0 ? a / b : -1.0; }

Figures figures(const std::vector<RunResult>& runs) {
  auto c = [&](const char* name, const char* key) { return counterOf(runs, name, key); };
  const char* single = "query/single_vs_raw";
  const char* batch = "query/batch10k_vs_raw";
  const char* perf = "query/single_vs_ddsperf";
  const double p50 = c(single, "p50_us"), raw = c(single, "raw_p50_us");
  const double beside_ddsperf = c(perf, "p50_us"), ddsperf_rtt = c(perf, "ddsperf_rtt_p50_us");
  const double batch_ms = c(batch, "p50_us") * 1e-3;
  const double vs_ddsperf = ratioOf(beside_ddsperf, ddsperf_rtt);
  Figures f = {
      {"p50_us", p50},
      {"p99_us", c(single, "p99_us")},
      // occ4d's own raw Cyclone ping-pong of the query's payload (bench_raw_dds.hpp)
      {"raw_pingpong_rtt_us", raw},
      {"raw_pingpong_rtt_p99_us", c(single, "raw_p99_us")},
      {"ratio_vs_raw_pingpong", c(single, "ratio_p50")},
      // Cyclone's ddsperf: what it prints (half the round trip) and the round trip
      {"ddsperf_printed_half_rtt_us", c(perf, "ddsperf_half_rtt_p50_us")},
      {"ddsperf_rtt_us", ddsperf_rtt},
      {"ddsperf_rtt_p99_us", c(perf, "ddsperf_rtt_p99_us")},
      {"query_p50_beside_ddsperf_us", beside_ddsperf},
      {"ratio_vs_ddsperf_rtt", vs_ddsperf},
      {"raw_pingpong_vs_ddsperf_rtt", ratioOf(raw, ddsperf_rtt)},
      {"batch10k_ms", batch_ms},
      {"batch10k_p99_ms", c(batch, "p99_us") * 1e-3},
      {"batch10k_raw_pingpong_rtt_ms", c(batch, "raw_p50_us") * 1e-3},
      {"batch10k_ratio_vs_raw_pingpong", c(batch, "ratio_p50")},
      {"in_process_p50_us", c("query/in_process_map", "p50_us")},
      {"in_process_10k_ms", c("query/in_process_10k", "p50_us") * 1e-3},
      {"target_p50_1.5x_ddsperf_rtt_met", double(vs_ddsperf > 0 && vs_ddsperf <= kTargetRatio), true},
      {"target_p50_1.5x_raw_pingpong_met", double(p50 > 0 && raw > 0 && p50 <= kTargetRatio * raw), true},
      {"target_batch10k_1ms_met", double(batch_ms > 0 && batch_ms <= kTargetBatchMs), true},
  };
  return f;
}

void summary(const std::vector<RunResult>& runs, bool json) {
  const Figures f = figures(runs);
  auto v = [&](const char* key) {
    for (const Figure& x : f)
      if (x.key == key) return x.value;
    return -1.0;
  };
  if (v("p50_us") < 0) return;
  if (json) {
    printFiguresJson(f);
    return;
  }
  std::printf(
      "\nsummary (same run; occ4d queries alternated call by call with occ4d's raw Cyclone ping-pong of\n"
      "the same payload, occ4d's transport config and QoS, and in slices with Cyclone's ddsperf ping):\n");
  std::printf(
      "  1 point: occ4d p50 %.1f us (p99 %.1f) vs raw ping-pong p50 %.1f us (p99 %.1f): %.2fx; "
      "target <= %.1fx: %s\n",
      v("p50_us"), v("p99_us"), v("raw_pingpong_rtt_us"), v("raw_pingpong_rtt_p99_us"),
      v("ratio_vs_raw_pingpong"), kTargetRatio,
      v("target_p50_1.5x_raw_pingpong_met") != 0 ? "met" : "NOT met");
  if (v("ddsperf_rtt_us") > 0)
    std::printf(
        "  1 point beside ddsperf: occ4d p50 %.1f us vs ddsperf round trip p50 %.1f us (it prints %.1f us, "
        "half "
        "the round trip; p99 %.1f us): %.2fx; target <= %.1fx: %s\n",
        v("query_p50_beside_ddsperf_us"), v("ddsperf_rtt_us"), v("ddsperf_printed_half_rtt_us"),
        v("ddsperf_rtt_p99_us"), v("ratio_vs_ddsperf_rtt"), kTargetRatio,
        v("target_p50_1.5x_ddsperf_rtt_met") != 0 ? "met" : "NOT met");
  else
    std::printf("  ddsperf: no figures (%s)\n", g_ddsperf.why().c_str());
  std::printf(
      "  10 000 points: occ4d p50 %.2f ms (p99 %.2f) vs raw ping-pong p50 %.2f ms: %.2fx; target <= %.1f ms: "
      "%s\n",
      v("batch10k_ms"), v("batch10k_p99_ms"), v("batch10k_raw_pingpong_rtt_ms"),
      v("batch10k_ratio_vs_raw_pingpong"), kTargetBatchMs,
      v("target_batch10k_1ms_met") != 0 ? "met" : "NOT met");
  std::printf("  in-process map: 1 point p50 %.2f us, 10 000 points p50 %.2f ms\n", v("in_process_p50_us"),
              v("in_process_10k_ms"));
}

SuiteRegistrar reg(
    {"query",
     "occupancy query round trips over DDS (1 and 10 000 points) vs ddsperf's round trip, raw ping-pong",
     summary, startServer, stopServer, figures});

}  // namespace
}  // namespace occ4d::bench
