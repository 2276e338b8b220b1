// occ4d-bench plan: model-level planner speed on realistic synthetic BEV scenes (a road with a
// crossing street, 12 moving cars with forecast halos, buildings), 200 x 200 at 0.5 m, 6 layers.
// The target (issue 5): 1800 candidates x 6 steps planned in <= 5 ms p50 on one core, counted
// from the BEV layers (cost-map build + sampling + costing + top-k evaluation).
//
// Then the service: a real occ4d-server process (plan_threads = 2, the machine's cores) with the
// demo scene fused, 16 client threads each with its own DDS participant planning back to back,
// and one more client timing single-point occupancy queries meanwhile, beside the same queries
// on the idle server in the same run. Target: >= 200 plans/s.
//
// The learned planner (planner profile `learned`: ego-speed sampler, every candidate scored by the
// learned scorer after the hard safety test, no branch and bound) beside the cost planners in the
// same run: model-level p50 (full and on prepared maps) against the reference and the ego-speed
// cost planner, and the same 16-client service case on a second server with planner=learned.
// Targets (issue 25): learned plan p50 <= 5 ms, >= 1000 plans/s with 16 clients.

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "bench_frames.hpp"
#include "bench_registry.hpp"
#include "bench_server.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/planner/learned_scorer.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/planner/synthetic.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::bench {
namespace {

constexpr double kTargetP50Ms = 5.0;
constexpr double kTargetPlansPerS = 200.0;
constexpr double kTargetLearnedP50Ms = 5.0;
constexpr double kTargetLearnedPlansPerS = 1000.0;
constexpr double kTargetQueryLoadedP99Us = 500.0;  // issue 29: no query waits behind planning
constexpr double kTargetFineLoadedMs = 100.0;      // issue 29: a 10 Hz fine stream keeps up while planning
constexpr int kDomain = 212;                       // listed in tests/integration/test_domains.hpp
constexpr int kDomainLearned = 214;                // the planner=learned server, listed there too
constexpr int kPlanClients = 16;
constexpr double kLoadSeconds = 6.0;
BenchServer g_server;          // planner=reference: the cost planner the service case always measured
BenchServer g_learned_server;  // planner=learned

planner::PlannerParams paramsOf(planner::PlannerProfile profile) {
  planner::PlannerParams p;
  planner::applyPlannerProfile(profile, &p);
  return p;
}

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

planner::PlanInput requestFor(size_t i, std::optional<Command> command) {
  planner::PlanInput r;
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

// The same two cases for another planner profile (learned, or the ego-speed cost planner whose
// sampler the learned one shares). A learned plan that fell back to the cost is an error here.
void planAllWith(benchmark::State& state, planner::PlannerProfile profile) {
  const planner::Planner p(paramsOf(profile));
  size_t evaluated = 0;
  timed(state, [&](size_t i) {
    const auto r = p.plan(scenes()[i % scenes().size()].scene, requestFor(i, std::nullopt));
    if (!r.status.ok()) state.SkipWithError(r.status.message.c_str());
    if (r.scorer != p.params().scorer) state.SkipWithError(("not scored as asked: " + r.scorer_note).c_str());
    evaluated = r.candidates_evaluated;
    benchmark::DoNotOptimize(r.best.cost);
  });
  state.counters["candidates"] = double(evaluated);
}

void planPreparedWith(benchmark::State& state, planner::PlannerProfile profile) {
  const planner::Planner p(paramsOf(profile));
  std::vector<planner::CostMaps> maps;
  for (const auto& s : scenes()) maps.push_back(*p.prepare(s.scene));
  timed(state, [&](size_t i) {
    const auto r = p.plan(maps[i % maps.size()], requestFor(i, std::nullopt));
    if (r.scorer != p.params().scorer) state.SkipWithError(("not scored as asked: " + r.scorer_note).c_str());
    benchmark::DoNotOptimize(r.best.cost);
  });
}

// Where the learned plan's time goes: the candidate rows (cost measures of every candidate) and
// the network on them, 1800 candidates x 6 steps on prepared maps.
void learnedFeatures(benchmark::State& state) {
  const planner::PlannerParams params = paramsOf(planner::PlannerProfile::kLearned);
  const planner::Planner p(params);
  std::vector<planner::CostMaps> maps;
  for (const auto& s : scenes()) maps.push_back(*p.prepare(s.scene));
  const std::vector<double> times = maps.front().layerTimes();
  std::vector<float> rows;
  std::vector<int> colliding;
  timed(state, [&](size_t i) {
    const planner::EgoState ego = requestFor(i, std::nullopt).ego;
    const auto c = planner::sampleCandidates(ego, times, params, params.seed);
    planner::learnedScorerFeatures(maps[i % maps.size()], c, 0, c.size(), ego, std::nullopt, params, &rows,
                                   &colliding);
    benchmark::DoNotOptimize(rows.data());
  });
}

void learnedNetwork(benchmark::State& state) {
  const auto scorer = planner::LearnedScorer::builtin();
  if (!scorer.ok()) {
    state.SkipWithError(scorer.status().message.c_str());
    return;
  }
  const std::vector<float> rows(1800 * size_t(planner::LearnedScorerLayout::kFeatures), 0.1f);
  timed(state, [&](size_t) {
    const auto s = (*scorer)->score(rows);
    benchmark::DoNotOptimize(s);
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

/// kPlanClients clients, each with its own DDS participant, planning back to back on `server`
/// from start() to stop(); replies whose planner is not `expect_planner` are counted.
class PlanClients {
 public:
  PlanClients(const BenchServer& server, std::string expect_planner) : expect_(std::move(expect_planner)) {
    for (int i = 0; i < kPlanClients; ++i)
      clients_.push_back(std::make_unique<client::Client>(server.options()));
    request_.ego.speed = 8.0;
    request_.top_k = 3;
    // The first plan builds the server's cost maps for this map version.
    const std::string first = clients_[0]->plan(request_).planner;
    if (first != expect_)
      std::fprintf(stderr, "occ4d-bench: the server's planner is '%s', not '%s'\n", first.c_str(),
                   expect_.c_str());
  }
  ~PlanClients() { stop(); }

  void start() {
    t0_ = std::chrono::steady_clock::now();
    for (int i = 0; i < kPlanClients; ++i)
      threads_.emplace_back([this, i] {
        pthread_setname_np(pthread_self(), "bench-plan");  // perf sched, top -H
        client::PlanRequest r = request_;
        r.ego.speed = 4.0 + double(i % 5) * 2.0;
        r.command = client::PlanCommand(int8_t(i % 4) - 1);
        while (!stop_.load()) {
          const auto s0 = std::chrono::steady_clock::now();
          try {
            const client::PlanAnswer a = clients_[size_t(i)]->plan(r);
            rtt_ms_[size_t(i)].push_back(
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s0).count());
            server_ms_[size_t(i)].push_back(a.plan_ms);
            if (a.planner != expect_) ++other_planner_;
          } catch (const std::exception&) {
            ++failures_;
          }
        }
      });
  }

  /// Joins the clients; plans/s over the time since start().
  void stop() {
    if (threads_.empty()) return;
    stop_ = true;
    for (auto& t : threads_) t.join();
    threads_.clear();
    seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

  void report(benchmark::State& state) const {
    std::vector<double> all_rtt, all_server;
    for (int i = 0; i < kPlanClients; ++i) {
      all_rtt.insert(all_rtt.end(), rtt_ms_[size_t(i)].begin(), rtt_ms_[size_t(i)].end());
      all_server.insert(all_server.end(), server_ms_[size_t(i)].begin(), server_ms_[size_t(i)].end());
    }
    state.counters["plans_per_s"] = double(all_rtt.size()) / seconds_;
    state.counters["plan_rtt_p50_ms"] = percentile(all_rtt, 0.5);
    state.counters["plan_rtt_p99_ms"] = percentile(all_rtt, 0.99);
    state.counters["server_plan_p50_ms"] = percentile(all_server, 0.5);
    state.counters["failures"] = double(failures_.load());
    state.counters["other_planner"] = double(other_planner_.load());
  }

 private:
  std::string expect_;
  client::PlanRequest request_;
  std::vector<std::unique_ptr<client::Client>> clients_;
  std::vector<std::thread> threads_;
  std::atomic<bool> stop_{false};
  std::atomic<size_t> failures_{0}, other_planner_{0};
  std::vector<std::vector<double>> rtt_ms_{size_t(kPlanClients)}, server_ms_{size_t(kPlanClients)};
  std::chrono::steady_clock::time_point t0_;
  double seconds_ = 0.0;
};

/// 16 clients planning back to back on `server` for kLoadSeconds, a 17th timing queries.
void planOverDds(benchmark::State& state, const BenchServer& server, const std::string& expect_planner) {
  for (auto _ : state) {
    client::Client query_client(server.options());
    const std::vector<double> idle = queryLatencies(query_client, nullptr, 2000);
    PlanClients planners(server, expect_planner);
    std::atomic<bool> stop{false};
    planners.start();
    std::vector<double> loaded;
    std::thread querier([&] {
      pthread_setname_np(pthread_self(), "bench-query");
      loaded = queryLatencies(query_client, &stop, 0);
    });
    std::this_thread::sleep_for(std::chrono::duration<double>(kLoadSeconds));
    stop = true;
    planners.stop();
    querier.join();
    planners.report(state);
    state.counters["query_idle_p50_us"] = percentile(idle, 0.5);
    state.counters["query_idle_p99_us"] = percentile(idle, 0.99);
    state.counters["query_loaded_p50_us"] = percentile(loaded, 0.5);
    state.counters["query_loaded_p99_us"] = percentile(loaded, 0.99);
  }
}

// ---- Fusion of fine frames while 16 clients plan (issue 29 item 3): a third occ4d-server (the
// same settings as the cost planner's) fed 512x512x40 x 5 step frames (~5 % occupied, 2.6 M map
// reports: fusion.fine_ms's frame) one after another, first quiet, then while the 16 clients
// plan; the server's own fuse time of each (status fuse_ms_last). Every fused frame is a new map
// version, so the planners also rebuild their cost maps from the fine layers: the mixed load.
constexpr int kDomainFusion = 228;  // listed in tests/integration/test_domains.hpp
// Untimed first, until the map holds its steady-state layers (fusion.fine_ms's 12 warm-up frames).
constexpr int kWarmFineFrames = 10, kQuietFineFrames = 5, kLoadedFineFrames = 10;
BenchServer g_fusion_server;

void fineFramesWhilePlanning(benchmark::State& state) {
  std::vector<ForecastFrame> frames;
  for (int i = 0; i < 4; ++i) frames.push_back(benchFrame(GridSpec::fine(), 5, 0.05, 11 + uint64_t(i), 0.0));
  for (auto _ : state) {
    client::FramePublisher pub(g_fusion_server.options());
    client::Client c(g_fusion_server.options());
    uint64_t fused = c.status().frames_fused;
    int n = 0;
    double publish_ms = 0.0;
    auto fuseNext = [&] {
      ForecastFrame& f = frames[size_t(n) % frames.size()];
      f.source_id = "bench-fine";
      f.stamp = 0.5 * double(n + 1);  // after the demo frame (stamp 0): the map's present moves on
      f.T_world_ego.translation() = Eigen::Vector3d(3.0 * f.stamp, 1.0, 0.0);
      ++n;
      return fuseIntoServer(pub, c, f, ++fused, &publish_ms);
    };
    std::vector<double> quiet, loaded, quiet_e2e, local_ms, quiet_publish;
    {
      // The baseline in the same run: each quiet frame also fused in this process, just before the
      // server gets it, into a map of the server's default parameters fed the same frames (the
      // demo frame first), timed like the server times it (the whole fuse call).
      server::TimeLayeredMap local(server::MapParams{});
      local.fuse(scene::BoxScene::demo().forecast(0.0, 6, 0.5, GridSpec::coarse(), "bench", 0));
      auto both = [&](bool timed) {
        ForecastFrame& f = frames[size_t(n) % frames.size()];
        f.stamp = 0.5 * double(n + 1);
        f.T_world_ego.translation() = Eigen::Vector3d(3.0 * f.stamp, 1.0, 0.0);
        const auto l0 = std::chrono::steady_clock::now();
        local.fuse(f);
        const double l_ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - l0).count();
        const auto t0 = std::chrono::steady_clock::now();
        const double ms = fuseNext();
        const double e2e =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        if (!timed) return;
        local_ms.push_back(l_ms);
        quiet.push_back(ms);
        quiet_e2e.push_back(ms < 0 ? -1.0 : e2e);
        quiet_publish.push_back(publish_ms);
      };
      for (int i = 0; i < kWarmFineFrames; ++i) both(false);
      for (int i = 0; i < kQuietFineFrames; ++i) both(true);
    }
    PlanClients planners(g_fusion_server, "reference");
    planners.start();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    std::vector<double> loaded_e2e;
    for (int i = 0; i < kLoadedFineFrames; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      loaded.push_back(fuseNext());
      loaded_e2e.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    planners.stop();
    if (std::find(quiet.begin(), quiet.end(), -1.0) != quiet.end() ||
        std::find(loaded.begin(), loaded.end(), -1.0) != loaded.end()) {
      state.SkipWithError("a fine frame was not fused within 60 s");
      return;
    }
    planners.report(state);
    state.counters["fine_quiet_p50_ms"] = percentile(quiet, 0.5);
    state.counters["fine_quiet_in_process_p50_ms"] = percentile(local_ms, 0.5);
    state.counters["fine_quiet_publish_to_fused_p50_ms"] = percentile(quiet_e2e, 0.5);
    state.counters["fine_quiet_publish_call_p50_ms"] = percentile(quiet_publish, 0.5);
    state.counters["fine_quiet_p95_ms"] = percentile(quiet, 0.95);
    state.counters["fine_loaded_p50_ms"] = percentile(loaded, 0.5);
    state.counters["fine_loaded_p95_ms"] = percentile(loaded, 0.95);
    state.counters["fine_loaded_publish_to_fused_p50_ms"] = percentile(loaded_e2e, 0.5);
  }
}

void planOverDdsCost(benchmark::State& state) { planOverDds(state, g_server, "reference"); }
void planOverDdsLearned(benchmark::State& state) { planOverDds(state, g_learned_server, "learned"); }
void planAllLearned(benchmark::State& state) { planAllWith(state, planner::PlannerProfile::kLearned); }
void planPreparedLearned(benchmark::State& state) {
  planPreparedWith(state, planner::PlannerProfile::kLearned);
}
void planAllEgoSpeed(benchmark::State& state) { planAllWith(state, planner::PlannerProfile::kEgoSpeed); }
void planPreparedEgoSpeed(benchmark::State& state) {
  planPreparedWith(state, planner::PlannerProfile::kEgoSpeed);
}

BENCHMARK(planOverDdsCost)
    ->Name("plan/dds_16_clients")
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();
BENCHMARK(planOverDdsLearned)
    ->Name("plan/dds_16_clients_learned")
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK(fineFramesWhilePlanning)
    ->Name("plan/dds_16_clients_fine_frames")
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

BENCHMARK(planAll)->Name("plan/all_1800x6")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(planForward)->Name("plan/forward_600x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(planPrepared)->Name("plan/prepared_maps_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(planAllLearned)->Name("plan/learned_all_1800x6")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(planPreparedLearned)
    ->Name("plan/learned_prepared_maps_1800x6")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
BENCHMARK(planAllEgoSpeed)->Name("plan/ego_speed_all_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(planPreparedEgoSpeed)
    ->Name("plan/ego_speed_prepared_maps_1800x6")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
BENCHMARK(learnedFeatures)->Name("plan/learned_rows_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(learnedNetwork)->Name("plan/learned_network_1800")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(buildMaps)->Name("plan/build_cost_maps_6")->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK(sample)->Name("plan/sample_1800x6")->Unit(benchmark::kMillisecond)->MinTime(1.0);

/// The learned planner's figures and their ratios to the cost planners of the same run (-1 where
/// a run is missing).
struct LearnedFigures {
  double cpu = -1, prepared = -1, per_s = -1;
  double vs_reference = -1, vs_ego_speed = -1, prepared_vs_reference = -1, prepared_vs_ego_speed = -1;
  double per_s_vs_reference = -1;
  bool p50_pass = false, dds_pass = false;
};

LearnedFigures learnedFigures(const std::vector<RunResult>& runs) {
  auto c = [&](const char* name, const char* key) { return counterOf(runs, name, key); };
  auto ratio = [](double a, double b) { return a > 0 && b > 0 ? a / b : -1.0; };
  LearnedFigures f;
  f.cpu = c("plan/learned_all_1800x6", "cpu_p50_ms");
  f.prepared = c("plan/learned_prepared_maps_1800x6", "cpu_p50_ms");
  f.per_s = c("plan/dds_16_clients_learned", "plans_per_s");
  f.vs_reference = ratio(f.cpu, c("plan/all_1800x6", "cpu_p50_ms"));
  f.vs_ego_speed = ratio(f.cpu, c("plan/ego_speed_all_1800x6", "cpu_p50_ms"));
  f.prepared_vs_reference = ratio(f.prepared, c("plan/prepared_maps_1800x6", "cpu_p50_ms"));
  f.prepared_vs_ego_speed = ratio(f.prepared, c("plan/ego_speed_prepared_maps_1800x6", "cpu_p50_ms"));
  f.per_s_vs_reference = ratio(f.per_s, c("plan/dds_16_clients", "plans_per_s"));
  f.p50_pass = f.cpu >= 0 && f.cpu <= kTargetLearnedP50Ms;
  f.dds_pass = f.per_s >= kTargetLearnedPlansPerS && c("plan/dds_16_clients_learned", "failures") == 0 &&
               c("plan/dds_16_clients_learned", "other_planner") == 0;
  return f;
}

Figures figures(const std::vector<RunResult>& runs) {
  auto c = [&](const char* name, const char* key) { return counterOf(runs, name, key); };
  const char* dds = "plan/dds_16_clients";
  const char* ldds = "plan/dds_16_clients_learned";
  const LearnedFigures l = learnedFigures(runs);
  const double cpu = c("plan/all_1800x6", "cpu_p50_ms"), per_s = c(dds, "plans_per_s");
  const char* fine = "plan/dds_16_clients_fine_frames";
  const double quiet95 = c(fine, "fine_quiet_p95_ms"), loaded95 = c(fine, "fine_loaded_p95_ms");
  const double qidle = c(dds, "query_idle_p99_us"), qload = c(dds, "query_loaded_p99_us");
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
      // The learned planner, beside the cost planners of the same run.
      {"ego_speed_p50_ms", c("plan/ego_speed_all_1800x6", "cpu_p50_ms")},
      {"ego_speed_prepared_p50_ms", c("plan/ego_speed_prepared_maps_1800x6", "cpu_p50_ms")},
      {"learned_p50_ms", l.cpu},
      {"learned_wall_p50_ms", c("plan/learned_all_1800x6", "p50_ms")},
      {"learned_prepared_p50_ms", l.prepared},
      {"learned_p50_vs_reference", l.vs_reference},
      {"learned_p50_vs_ego_speed", l.vs_ego_speed},
      {"learned_prepared_vs_reference", l.prepared_vs_reference},
      {"learned_prepared_vs_ego_speed", l.prepared_vs_ego_speed},
      {"learned_per_s_16_clients", l.per_s},
      {"learned_per_s_vs_reference", l.per_s_vs_reference},
      {"learned_dds_rtt_p50_ms", c(ldds, "plan_rtt_p50_ms")},
      {"learned_dds_rtt_p99_ms", c(ldds, "plan_rtt_p99_ms")},
      {"learned_server_plan_p50_ms", c(ldds, "server_plan_p50_ms")},
      {"learned_query_while_planning_p99_us", c(ldds, "query_loaded_p99_us")},
      {"learned_failures", c(ldds, "failures")},
      {"learned_other_planner_replies", c(ldds, "other_planner")},
      {"target_learned_p50_5ms_met", double(l.p50_pass), true},
      {"target_learned_1000_per_s_met", double(l.dds_pass), true},
      // Fine frames fused while 16 clients plan, beside the same server's quiet frames (same run).
      {"fine_frame_quiet_p50_ms", c(fine, "fine_quiet_p50_ms")},
      {"fine_frame_quiet_in_process_p50_ms", c(fine, "fine_quiet_in_process_p50_ms")},
      {"fine_frame_quiet_vs_in_process_p50",
       c(fine, "fine_quiet_in_process_p50_ms") > 0
           ? c(fine, "fine_quiet_p50_ms") / c(fine, "fine_quiet_in_process_p50_ms")
           : -1.0},
      // From the publish call to the status showing the frame fused: transport, decoding and fusion.
      {"fine_frame_quiet_publish_to_fused_p50_ms", c(fine, "fine_quiet_publish_to_fused_p50_ms")},
      {"fine_frame_quiet_publish_call_p50_ms", c(fine, "fine_quiet_publish_call_p50_ms")},
      {"fine_frame_while_planning_publish_to_fused_p50_ms", c(fine, "fine_loaded_publish_to_fused_p50_ms")},
      {"fine_frame_quiet_p95_ms", quiet95},
      {"fine_frame_while_planning_p50_ms", c(fine, "fine_loaded_p50_ms")},
      {"fine_frame_while_planning_p95_ms", loaded95},
      {"fine_frame_while_planning_vs_quiet_p95", quiet95 > 0 && loaded95 > 0 ? loaded95 / quiet95 : -1.0},
      {"fine_frames_plans_per_s", c(fine, "plans_per_s")},
      {"fine_frames_plan_failures", c(fine, "failures")},
      {"target_fine_frame_while_planning_100ms_met", double(loaded95 > 0 && loaded95 <= kTargetFineLoadedMs),
       true},
      {"query_while_planning_vs_idle_p99", qidle > 0 && qload > 0 ? qload / qidle : -1.0},
      {"target_query_while_planning_p99_500us_met", double(qload > 0 && qload <= kTargetQueryLoadedP99Us),
       true},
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
  const LearnedFigures l = learnedFigures(runs);
  if (json) {
    std::printf(
        "{\"suite\":\"plan\",\"plan_1800x6_p50_ms\":%.4f,\"plan_1800x6_cpu_p50_ms\":%.4f,\"target_p50_ms\":%."
        "1f,"
        "\"pass\":%s,\"forward_600x6_cpu_p50_ms\":%.4f,\"prepared_1800x6_cpu_p50_ms\":%.4f,"
        "\"build_maps_cpu_p50_ms\":%.4f,\"sample_cpu_p50_ms\":%.4f,\"dds_16_clients_plans_per_s\":%.1f,"
        "\"dds_plan_rtt_p50_ms\":%.2f,\"dds_plan_rtt_p99_ms\":%.2f,\"query_idle_p99_us\":%.1f,"
        "\"query_while_planning_p50_us\":%.1f,\"query_while_planning_p99_us\":%.1f,\"dds_target_met\":%s,",
        wall, cpu, kTargetP50Ms, pass ? "true" : "false", counter("plan/forward_600x6", "cpu_p50_ms"),
        counter("plan/prepared_maps_1800x6", "cpu_p50_ms"), counter("plan/build_cost_maps_6", "cpu_p50_ms"),
        counter("plan/sample_1800x6", "cpu_p50_ms"), plans_per_s, counter(dds, "plan_rtt_p50_ms"),
        counter(dds, "plan_rtt_p99_ms"), counter(dds, "query_idle_p99_us"),
        counter(dds, "query_loaded_p50_us"), counter(dds, "query_loaded_p99_us"),
        dds_pass ? "true" : "false");
    const char* ldds = "plan/dds_16_clients_learned";
    std::printf(
        // The same object goes on: the learned planner (learned_*) and the ego-speed cost planner
        // (ego_speed_*) of the same run, and the learned planner's ratios to the cost planners.
        "\"learned_1800x6_cpu_p50_ms\":%.4f,"
        "\"learned_prepared_1800x6_cpu_p50_ms\":%.4f,\"ego_speed_1800x6_cpu_p50_ms\":%.4f,"
        "\"ego_speed_prepared_1800x6_cpu_p50_ms\":%.4f,\"learned_vs_reference_p50\":%.3f,"
        "\"learned_vs_ego_speed_p50\":%.3f,\"learned_prepared_vs_reference\":%.3f,"
        "\"learned_prepared_vs_ego_speed\":%.3f,\"learned_target_p50_ms\":%.1f,\"learned_pass\":%s,"
        "\"dds_16_clients_learned_plans_per_s\":%.1f,\"learned_vs_reference_plans_per_s\":%.3f,"
        "\"learned_dds_plan_rtt_p50_ms\":%.2f,\"learned_dds_plan_rtt_p99_ms\":%.2f,"
        "\"learned_dds_target_plans_per_s\":%.0f,\"learned_dds_target_met\":%s}\n",
        l.cpu, l.prepared, counter("plan/ego_speed_all_1800x6", "cpu_p50_ms"),
        counter("plan/ego_speed_prepared_maps_1800x6", "cpu_p50_ms"), l.vs_reference, l.vs_ego_speed,
        l.prepared_vs_reference, l.prepared_vs_ego_speed, kTargetLearnedP50Ms, l.p50_pass ? "true" : "false",
        l.per_s, l.per_s_vs_reference, counter(ldds, "plan_rtt_p50_ms"), counter(ldds, "plan_rtt_p99_ms"),
        kTargetLearnedPlansPerS, l.dds_pass ? "true" : "false");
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
  if (l.cpu >= 0) {
    std::printf(
        "  learned planner (ego-speed sampler, learned scorer on all 1800): CPU p50 %.3f ms (wall %.3f ms), "
        "target <= %.1f ms: %s\n",
        l.cpu, counter("plan/learned_all_1800x6", "p50_ms"), kTargetLearnedP50Ms,
        l.p50_pass ? "PASS" : "FAIL");
    std::printf("    %.2fx the reference cost planner, %.2fx the ego-speed cost planner (CPU p50 %.3f ms)\n",
                l.vs_reference, l.vs_ego_speed, counter("plan/ego_speed_all_1800x6", "cpu_p50_ms"));
    std::printf("    on prepared maps: CPU p50 %.3f ms, %.2fx reference, %.2fx ego-speed (CPU p50 %.3f ms)\n",
                l.prepared, l.prepared_vs_reference, l.prepared_vs_ego_speed,
                counter("plan/ego_speed_prepared_maps_1800x6", "cpu_p50_ms"));
  }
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
  const char* fine = "plan/dds_16_clients_fine_frames";
  if (counter(fine, "fine_loaded_p95_ms") >= 0)
    std::printf(
        "  fine 512x512x40 x 5 step frames fused by a third server: quiet p50 %.1f ms p95 %.1f ms; while %d "
        "clients plan (%.0f plans/s) p50 %.1f ms p95 %.1f ms (%.2fx quiet), target <= %.0f ms\n",
        counter(fine, "fine_quiet_p50_ms"), counter(fine, "fine_quiet_p95_ms"), kPlanClients,
        counter(fine, "plans_per_s"), counter(fine, "fine_loaded_p50_ms"),
        counter(fine, "fine_loaded_p95_ms"),
        counter(fine, "fine_loaded_p95_ms") / counter(fine, "fine_quiet_p95_ms"), kTargetFineLoadedMs);
  if (counter(fine, "fine_quiet_in_process_p50_ms") > 0)
    std::printf(
        "    the same frames fused in this process (same run): p50 %.1f ms (the server's %.2fx); publish "
        "call to "
        "fused p50 %.0f ms quiet (the publish call %.0f ms), %.0f ms while planning\n",
        counter(fine, "fine_quiet_in_process_p50_ms"),
        counter(fine, "fine_quiet_p50_ms") / counter(fine, "fine_quiet_in_process_p50_ms"),
        counter(fine, "fine_quiet_publish_to_fused_p50_ms"), counter(fine, "fine_quiet_publish_call_p50_ms"),
        counter(fine, "fine_loaded_publish_to_fused_p50_ms"));
  const char* ldds = "plan/dds_16_clients_learned";
  if (l.per_s >= 0) {
    std::printf("\nplan service, planner=learned (a second occ4d-server, same settings and clients)\n");
    std::printf(
        "  %.0f plans/s (%.2fx the reference server), target >= %.0f: %s; round trip p50 %.2f ms p99 %.2f "
        "ms (server plan p50 %.2f ms); failures %.0f, replies not by the learned planner %.0f\n",
        l.per_s, l.per_s_vs_reference, kTargetLearnedPlansPerS, l.dds_pass ? "PASS" : "FAIL",
        counter(ldds, "plan_rtt_p50_ms"), counter(ldds, "plan_rtt_p99_ms"),
        counter(ldds, "server_plan_p50_ms"), counter(ldds, "failures"), counter(ldds, "other_planner"));
    std::printf("  single-point occupancy query while planning: p50 %.0f us p99 %.0f us\n",
                counter(ldds, "query_loaded_p50_us"), counter(ldds, "query_loaded_p99_us"));
  }
}

const SuiteRegistrar kPlanSuite(
    {"plan",
     "planner: 1800 candidates x 6 steps, p50 vs the 5 ms target; plans/s with 16 DDS "
     "clients vs 200, query p99 while planning; the learned planner beside it (5 ms, 1000 plans/s)",
     summary,
     [] {
       return g_server.start(kDomain, {"--set", "plan_threads=2", "--set", "planner=reference"}) &&
              g_learned_server.start(kDomainLearned,
                                     {"--set", "plan_threads=2", "--set", "planner=learned"}) &&
              g_fusion_server.start(kDomainFusion, {"--set", "plan_threads=2", "--set", "planner=reference"});
     },
     [] {
       g_server.stop();
       g_learned_server.stop();
       g_fusion_server.stop();
     },
     figures});

}  // namespace
}  // namespace occ4d::bench
