// occ4d-bench sim: simulator and metric costs. The target (issue 3): 100 coarse sequences
// (h = 2, f = 4) written in <= 2 min on 2 cores; this suite measures the CPU side of it (scene,
// rasterisation, observation model) so the disk share can be told apart, and the metric costs
// occ4d-eval pays per sequence.

#include <cstdio>

#include "bench_registry.hpp"
#include "occ4d/metrics/occupancy.hpp"
#include "occ4d/metrics/vpq.hpp"
#include "occ4d/sim/sequence.hpp"

namespace occ4d::bench {
namespace {

constexpr double kTargetSecondsFor100 = 120.0;

void generateCoarse(benchmark::State& state) {
  sim::SequenceParams p;
  uint64_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(sim::generateSequence(p, 1, i++));
}

void generateFine(benchmark::State& state) {
  sim::SequenceParams p;
  p.grid = GridSpec::fine();
  uint64_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(sim::generateSequence(p, 1, i++));
}

const sim::SequenceData& sample() {
  static const sim::SequenceData s = sim::generateSequence(sim::SequenceParams{}, 1, 0);
  return s;
}

void confusionSequence(benchmark::State& state) {
  const sim::SequenceData& s = sample();
  for (auto _ : state) {
    metrics::ForecastConfusion fc(17, s.future + 1);
    for (int j = 0; j <= s.future; ++j) {
      metrics::SparseLabels l;
      for (const auto& v : s.frameAt(j)->semantics) l.push_back({v.index, v.label});
      static_cast<void>(fc.add(j, l, l, s.grid.numVoxels()));  // the labels are the sequence's own
    }
    benchmark::DoNotOptimize(fc);
  }
}

void vpqSequence(benchmark::State& state) {
  const sim::SequenceData& s = sample();
  std::vector<std::vector<metrics::InstanceVoxel>> gt;
  std::vector<std::vector<metrics::MovableVoxel>> pred;
  for (int j = 0; j <= s.future; ++j) {
    gt.emplace_back();
    pred.emplace_back();
    for (const auto& m : s.frameAt(j)->movable) {
      gt.back().push_back({m.index, m.instance});
      pred.back().push_back({m.index, 1.0f, m.flow});
    }
  }
  for (auto _ : state) {
    metrics::VpqAccumulator acc;
    benchmark::DoNotOptimize(acc.addSample(s.grid, gt, pred));
  }
}

BENCHMARK(generateCoarse)->Name("sim/generate_coarse_h2_f4")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(generateFine)->Name("sim/generate_fine_h2_f4")->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(confusionSequence)
    ->Name("sim/confusion_17cls_5_frames")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
BENCHMARK(vpqSequence)->Name("sim/vpq_5_frames")->Unit(benchmark::kMillisecond)->MinTime(1.0);

void summary(const std::vector<RunResult>& runs, bool json) {
  const RunResult* gen = findRun(runs, "sim/generate_coarse_h2_f4");
  if (!gen) return;
  // Two threads generate independent sequences; CPU per sequence / 2 is the wall-time floor.
  const double est = gen->cpu_time_ms * 100.0 / 2.0 / 1e3;
  if (json)
    std::printf("{\"sim_100_sequences_cpu_s_on_2_cores\": %.2f, \"target_s\": %.0f, \"met\": %s}\n", est,
                kTargetSecondsFor100, est <= kTargetSecondsFor100 ? "true" : "false");
  else
    std::printf("100 coarse sequences: %.1f s of CPU on 2 cores (target %.0f s incl. writing) -> %s\n", est,
                kTargetSecondsFor100, est <= kTargetSecondsFor100 ? "met" : "NOT met");
}

const SuiteRegistrar kRegistrar{{"sim", "occ4d-sim scene/sequence generation and occ4d-eval metric costs",
                                 summary, nullptr, nullptr, nullptr}};

}  // namespace
}  // namespace occ4d::bench
