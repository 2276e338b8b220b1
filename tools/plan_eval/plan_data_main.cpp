// occ4d-plan-data: training data for the learned planner (model/learned_planner/train.py).
//
//   occ4d-plan-data -n 3000 --seed 201 -f kinematic -f oracle -o /tmp/plan-train.npz
//
// Per simulated sequence (tools/sim, 0.5 s steps, 6 future steps) and per layer source (as
// occ4d-plan-eval: oracle, or a forecaster run on the observed history), the candidates the
// learned planner chooses among (its sampler, the command's third) with exactly the feature rows
// the planner scores (planner::learnedScorerFeatures), and what the expert did: each candidate's
// L2 to the expert trajectory per step, the steps where it collides with ground-truth movables
// (the metric's box, not counting steps where the expert itself collides), and how many of its
// waypoints the planner's own hard safety test flags on the forecast. Nothing here is from a real
// sequence: the real sets are for evaluation only.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "occ4d/metrics/planning.hpp"
#include "occ4d/planner/learned_scorer.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/sim/npy.hpp"
#include "occ4d/sim/sequence.hpp"
#include "plan_sources.hpp"

using namespace occ4d;

int main(int argc, char** argv) {
  CLI::App app{"occ4d-plan-data: candidate features and expert targets for training the learned planner"};
  int n = 1000;
  uint64_t seed = 201;
  std::vector<std::string> sources{"kinematic"};
  std::string out;
  bool quiet = false;
  app.add_option("-n,--sequences", n, "number of simulated sequences")->check(CLI::Range(1, 100000));
  app.add_option("--seed", seed, "simulator set seed (name it in the model card)");
  int first = 0;
  app.add_option("--first", first, "index of the first sequence of the set (to split a set over processes)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("-f,--forecast", sources,
                 "where the layers come from (oracle or a forecaster: kinematic, learned, ...); repeat for "
                 "several: each sequence gives one sample per source (default kinematic)");
  std::vector<std::string> sensors{"voxel"};
  app.add_option("--sensor", sensors,
                 "the simulated observations' sensor, as occ4d-sim --sensor (voxel, nuscenes32, pandar64, "
                 "nuscenes32-rays, pandar64-rays); repeat for a mix: sequence i uses the (i mod count)-th "
                 "(default voxel)")
      ->check(CLI::IsMember(sim::sensorNames()));
  std::string traffic = "default";
  app.add_option("--traffic", traffic,
                 "the simulated traffic mix, as occ4d-sim --traffic (default, real-span)")
      ->check(CLI::IsMember({"default", "real-span"}));
  app.add_option("-o,--out", out, "output .npz")->required();
  app.add_flag("-q,--quiet", quiet, "no progress line");
  CLI11_PARSE(app, argc, argv);

  using L = planner::LearnedScorerLayout;
  planner::PlannerParams params;
  planner::applyPlannerProfile(planner::PlannerProfile::kLearned, &params);
  std::vector<tools::LayerSource> layer_sources;
  for (const std::string& name : sources) {
    StatusOr<tools::LayerSource> s = tools::makeLayerSource(name);
    if (!s.ok()) {
      std::fprintf(stderr, "occ4d-plan-data: --forecast %s: %s\n", name.c_str(), s.status().message.c_str());
      return 2;
    }
    layer_sources.push_back(std::move(s).value());
  }
  sim::SequenceParams sp;
  sp.future = L::kSteps;
  sp.scene.traffic = *sim::trafficFromName(traffic);
  const metrics::EgoFootprint metric_footprint;

  std::vector<float> features, l2;
  std::vector<uint8_t> gt_collision;
  std::vector<int32_t> forecast_colliding, source_of, command_of, sequence_of;
  std::vector<float> ego_of, expert, cv_l2;
  std::vector<uint8_t> cv_collision;
  size_t per_sample = 0;
  int samples = 0, skipped = 0;
  for (int i = 0; i < n; ++i) {
    sp.observation.sensor = *sim::sensorFromName(sensors[size_t(first + i) % sensors.size()]);
    const sim::SequenceData seq = sim::generateSequence(sp, seed, uint64_t(first + i));
    const planner::EgoState ego = tools::egoState(seq);
    const std::vector<metrics::BevOccupancy> bev = tools::groundTruthBev(seq);
    metrics::Trajectory straight;
    for (int j = 1; j <= seq.future; ++j) straight.push_back({ego.speed * j * seq.dt, 0.0});
    for (size_t s = 0; s < layer_sources.size(); ++s) {
      const StatusOr<planner::PlanningScene> scene = tools::sceneFor(layer_sources[s], params.grid, seq);
      if (!scene.ok()) {
        std::fprintf(stderr, "%s: %s\n", seq.name.c_str(), scene.status().message.c_str());
        ++skipped;
        continue;
      }
      const StatusOr<planner::CostMaps> maps = planner::CostMaps::build(*scene, params);
      if (!maps.ok() || !planner::learnedScorerAccepts(maps->layerTimes()).ok()) {
        std::fprintf(stderr, "%s: cost maps: %s\n", seq.name.c_str(),
                     maps.ok() ? "layers the scorer does not take" : maps.status().message.c_str());
        ++skipped;
        continue;
      }
      const std::vector<planner::Candidate> candidates =
          planner::sampleCandidates(ego, maps->layerTimes(), params, params.seed);
      const auto [begin, end] = planner::commandRange(candidates.size(), seq.command);
      if (per_sample == 0) per_sample = end - begin;
      if (end - begin != per_sample) {
        std::fprintf(stderr, "%s: %zu candidates, not %zu\n", seq.name.c_str(), end - begin, per_sample);
        ++skipped;
        continue;
      }
      std::vector<float> f;
      std::vector<int> colliding;
      planner::learnedScorerFeatures(*maps, candidates, begin, end, ego, seq.command, params, &f, &colliding);
      features.insert(features.end(), f.begin(), f.end());
      for (size_t k = begin; k < end; ++k) {
        metrics::Trajectory t;
        for (const planner::Waypoint& w : candidates[k].trajectory.waypoints) t.push_back(w.p_ego);
        for (double e : metrics::l2PerStep(t, seq.ego_trajectory)) l2.push_back(float(e));
        for (uint8_t c : metrics::collisionsPerStep(t, seq.ego_trajectory, bev, metric_footprint).collided)
          gt_collision.push_back(c);
        forecast_colliding.push_back(colliding[k - begin]);
      }
      for (double e : metrics::l2PerStep(straight, seq.ego_trajectory)) cv_l2.push_back(float(e));
      for (uint8_t c :
           metrics::collisionsPerStep(straight, seq.ego_trajectory, bev, metric_footprint).collided)
        cv_collision.push_back(c);
      for (const Eigen::Vector2d& p : seq.ego_trajectory) {
        expert.push_back(float(p.x()));
        expert.push_back(float(p.y()));
      }
      source_of.push_back(int32_t(s));
      command_of.push_back(int32_t(seq.command));
      sequence_of.push_back(first + i);
      ego_of.push_back(float(ego.speed));
      ego_of.push_back(float(ego.curvature));
      ++samples;
    }
    if (!quiet && ((i + 1) % 10 == 0 || i + 1 == n))
      std::fprintf(stderr, "\rocc4d-plan-data: %d/%d sequences", i + 1, n);
  }
  if (!quiet) std::fprintf(stderr, "\n");
  if (samples == 0) {
    std::fprintf(stderr, "occ4d-plan-data: no samples\n");
    return 1;
  }
  const size_t S = size_t(samples), C = per_sample, T = size_t(L::kSteps);
  sim::npy::NpzWriter npz;
  npz.add("features", sim::npy::toNpy(features, {S, C, size_t(L::kFeatures)}));
  npz.add("l2", sim::npy::toNpy(l2, {S, C, T}));
  npz.add("gt_collision", sim::npy::toNpy(gt_collision, {S, C, T}));
  npz.add("forecast_colliding", sim::npy::toNpy(forecast_colliding, {S, C}));
  npz.add("cv_l2", sim::npy::toNpy(cv_l2, {S, T}));
  npz.add("cv_collision", sim::npy::toNpy(cv_collision, {S, T}));
  npz.add("expert", sim::npy::toNpy(expert, {S, T, 2}));
  npz.add("source", sim::npy::toNpy(source_of, {S}));
  npz.add("command", sim::npy::toNpy(command_of, {S}));
  npz.add("sequence", sim::npy::toNpy(sequence_of, {S}));
  npz.add("ego", sim::npy::toNpy(ego_of, {S, 2}));
  if (const Status st = npz.write(out); !st.ok()) {
    std::fprintf(stderr, "occ4d-plan-data: %s: %s\n", out.c_str(), st.message.c_str());
    return 1;
  }
  std::string names;
  for (const std::string& s : sources) names += (names.empty() ? "" : ",") + s;
  std::printf(
      "occ4d-plan-data: %d samples (%d sequences of seed %llu x sources %s, %zu candidates each, %d "
      "skipped) -> %s\n",
      samples, n, (unsigned long long)seed, names.c_str(), C, skipped, out.c_str());
  return 0;
}
