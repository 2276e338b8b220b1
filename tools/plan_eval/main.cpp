// occ4d-plan-eval: open-loop planning on simulated sequences, Drive-OccWorld Table 4 style.
//
//   occ4d-plan-eval -n 1000 --seed 1                                  (oracle BEV only)
//   occ4d-plan-eval -n 1000 --seed 1 --forecast oracle --forecast kinematic --forecast static
//   occ4d-plan-eval -n 1000 --seed 1 -f oracle -f kinematic --sampler ego-speed -v   (why plans collide)
//   occ4d-plan-eval --gt DIR -f oracle -f kinematic -f static        (a sequence set on disk, e.g. imported)
//
// Per sequence (tools/sim, 0.5 s steps, 6 future steps = 3 s; or every sequence of a set directory
// written by occ4d-sim or occ4d-import, its own h and f) the planner gets BEV layers from a
// source of future occupancy, the ego's present speed and curvature (from its last two poses) and
// ST-P3's command (from the ground-truth trajectory, as in the paper). Sources:
//   oracle     the ground-truth future (inflated movable boxes as movable, driveable-surface voxels
//              as road, every non-ground voxel as volume);
//   kinematic  model/forecast's kinematic forecaster on the observed history (the simulator's
//              observation model: occlusion, dropout, noise), with no action condition -- the
//              planner's own future is what is being chosen, and the ground truth must not leak;
//   static     the present observation held for every future step (a floor for forecasting).
// Every source's voxels become BEV layers through planner::planningSceneFromLayers, the same
// function the server's plan, check and rollout use, so these figures are the server's planner.
// Every source plans on the same sequences in one run. Its trajectory is scored against the ground-truth
// ego trajectory with model/metrics (L2, collision of the ego footprint with ground-truth movable
// occupancy, not counting steps where the ground truth itself collides), beside a baseline that
// holds the present speed straight ahead. The paper's figures are printed beside for reference:
// they are on nuScenes with learned forecasts, so they are context, not a like-for-like match.

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <map>
#include <string>
#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/metrics/planning.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/sim/sequence.hpp"
#include "occ4d/sim/sequence_io.hpp"
#include "occ4d/tools/learned_model_file.hpp"
#include "plan_sources.hpp"

using namespace occ4d;

namespace {

/// One source of future occupancy the planner is evaluated on, and its scores.
struct Source {
  tools::LayerSource layers;
  metrics::PlanningAccumulator scores;
  int collided_sequences = 0;
  double distance_2s = 0.0;  ///< summed path length of the plans over their first 2 s
  double plan_ms = 0.0;
  int planned = 0;
  Source(tools::LayerSource l, double dt, const metrics::EgoFootprint& fp)
      : layers(std::move(l)), scores(dt, fp) {}
  const std::string& name() const { return layers.name; }
  bool isOracle() const { return !layers.forecaster; }
};

/// " COLLIDES at t = 2.5,3.0" for the counted collision steps (those where the plan overlaps
/// ground-truth movables and the expert does not), or "".
std::string collisionTimes(const metrics::StepCollisions& coll, double dt) {
  std::string hits;
  for (size_t j = 0; j < coll.collided.size(); ++j)
    if (coll.collided[j]) {
      char t[16];
      std::snprintf(t, sizeof t, "%.1f", dt * double(j + 1));
      hits += (hits.empty() ? " COLLIDES at t = " : ",") + std::string(t);
    }
  return hits;
}

/// Why the plan collides, for -v: at its first counted collision step, which ground-truth instance
/// it hits and where (relative to the planned pose: ahead / behind / beside), the planned and the
/// expert speed over that step, and what the planner's own layers showed there (its collision flag
/// and clearance): "seen" collisions are accepted cost, "unseen" ones are forecast misses.
std::string collisionCause(const sim::SequenceData& seq, const planner::TrajectoryEvaluation& best,
                           const metrics::Trajectory& plan, const metrics::StepCollisions& coll,
                           const metrics::EgoFootprint& fp) {
  size_t j = 0;
  while (j < coll.collided.size() && !coll.collided[j]) ++j;
  if (j == coll.collided.size()) return "";
  const std::vector<double> yaw = metrics::trajectoryHeadings(plan);
  const Eigen::Vector2d c = metrics::footprintCentre(plan[j], yaw[j], fp);
  const Eigen::Vector2d fwd(std::cos(yaw[j]), std::sin(yaw[j]));
  // (along, left of) the planned heading, from the planned footprint's centre.
  auto local = [&](const Eigen::Vector2d& p) {
    const Eigen::Vector2d d = p - c;
    return Eigen::Vector2d(d.dot(fwd), fwd.x() * d.y() - fwd.y() * d.x());
  };
  // The instance with the most label voxels in the footprint grown by 0.3 m (a little looser than
  // the metric's cell-centre test, so that the instance touched is found).
  struct Hit {
    int voxels = 0;
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();  // of their centres
    uint8_t cls = 0;
  };
  std::map<uint32_t, Hit> hits;  // by instance id
  for (const sim::MovableLabel& m : seq.frameAt(int(j) + 1)->movable) {
    if (!isMovableClass(m.cls)) continue;
    const Eigen::Vector2d p = seq.grid.centerOfIndex(m.index).head<2>().cast<double>();
    const Eigen::Vector2d q = local(p);
    if (std::abs(q.x()) > 0.5 * fp.length + 0.3 || std::abs(q.y()) > 0.5 * fp.width + 0.3) continue;
    Hit& h = hits[m.instance];
    h.voxels += 1;
    h.sum += p;
    h.cls = m.cls;
  }
  std::string where = "?";
  std::string what = "object";
  int most = 0;
  for (const auto& [id, h] : hits)
    if (h.voxels > most) {
      most = h.voxels;
      const Eigen::Vector2d q = local(h.sum / h.voxels);
      where = std::abs(q.x()) >= std::abs(q.y()) ? (q.x() > 0 ? "ahead" : "behind")
                                                 : (q.y() > 0 ? "left" : "right");
      what = std::string(className(h.cls));
    }
  const double dt = seq.dt;
  auto speed = [&](const std::vector<Eigen::Vector2d>& t) {
    return (j == 0 ? t[0] : Eigen::Vector2d(t[j] - t[j - 1])).norm() / dt;
  };
  const auto& w = best.waypoints.at(j);
  char buf[200];
  std::snprintf(buf, sizeof buf, " [%s %s; speed plan %.1f expert %.1f m/s; layers: %s, clearance %.1f m]",
                what.c_str(), where.c_str(), speed(plan), speed(seq.ego_trajectory),
                w.collision ? "seen" : "unseen", w.clearance);
  return buf;
}

/// Length of the polyline origin -> waypoints[0] -> ... over its first `steps` waypoints.
double pathLength(const metrics::Trajectory& t, double steps) {
  double len = 0.0;
  Eigen::Vector2d prev = Eigen::Vector2d::Zero();
  for (size_t j = 0; j < t.size() && double(j) < steps - 1e-9; ++j) {
    len += (t[j] - prev).norm();
    prev = t[j];
  }
  return len;
}

void printRow(const std::string& label, const metrics::HorizonValues& l2, const metrics::HorizonValues& col) {
  std::printf("  %-34s %5.2f %5.2f %5.2f | %5.2f   %5.2f %5.2f %5.2f | %5.2f\n", label.c_str(), l2.at1,
              l2.at2, l2.at3, l2.average(), 100 * col.at1, 100 * col.at2, 100 * col.at3, 100 * col.average());
}
void printPaper(const char* name, double a, double b, double c, double d, double e, double f, double g,
                double h) {
  std::printf("  %-34s %5.2f %5.2f %5.2f | %5.2f   %5.2f %5.2f %5.2f | %5.2f\n", name, a, b, c, d, e, f, g,
              h);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "occ4d-plan-eval: the planner on simulated sequences, with oracle or forecast BEV layers (Table 4)"};
  int n = 200;
  uint64_t seed = 1;
  std::string layout;
  double max_collision_3s = 0.001;
  bool verbose = false, perfect_observation = false;
  std::vector<double> weights;
  planner::PlannerParams planner_params;
  std::vector<std::string> sources{"oracle"};
  std::string gt_dir;
  app.add_option("--gt", gt_dir,
                 "plan on every sequence of this set directory (occ4d-sim -o or occ4d-import output; the "
                 "recorded ego "
                 "trajectory is the expert) instead of generating sequences; -n, --seed, --layout and "
                 "--no-observation-noise do not apply")
      ->check(CLI::ExistingDirectory);
  app.add_option("-n,--sequences", n, "number of simulated sequences")->check(CLI::Range(1, 100000));
  app.add_option("--seed", seed, "simulator set seed");
  app.add_option("--layout", layout, "straight | curve | intersection (default: the simulator's mix)");
  app.add_option(
      "-f,--forecast", sources,
      "where the future layers come from: oracle (ground truth) or a forecaster by name (kinematic, "
      "static, learned, learned-net); repeat to compare several on the same sequences (default: oracle)");
  std::string sensor = "voxel";
  app.add_option("--sensor", sensor,
                 "whose scan rings the simulated observations sample the ground with: voxel (all ground "
                 "seen), nuscenes32 (HDL-32E) or pandar64")
      ->check(CLI::IsMember(sim::sensorNames()))
      ->capture_default_str();
  app.add_flag("--no-observation-noise", perfect_observation,
               "forecasters see the ground truth of the past instead of the observation model's output");
  std::string learned_model;
  app.add_option("--learned-model", learned_model,
                 "ONNX model (e.g. one model/learned/train.py wrote) for -f learned / learned-net, "
                 "instead of the built-in one");
  app.add_option(
      "--max-collision-3s", max_collision_3s,
      "pass bound on the NoAvg collision rate at 3 s with oracle layers (when oracle is a source)");
  app.add_option(
         "--weights", weights,
         "per-request cost weights safety headway road volume comfort progress (default: the reference)")
      ->expected(6);
  std::string planner_name(planner::plannerProfileName(planner::kDefaultPlannerProfile));
  app.add_option("--planner", planner_name,
                 "planner: learned (ego-speed sampler, the learned scorer among the candidates that pass the "
                 "hard safety test), ego-speed or reference (cost argmin with that sampler); default the "
                 "server's default, " +
                     planner_name);
  std::string learned_planner_model;
  app.add_option(
      "--learned-planner-model", learned_planner_model,
      "ONNX scorer (e.g. one model/learned_planner/train.py wrote) for --planner learned, instead of "
      "the built-in one");
  std::string sampler_name;
  app.add_option(
      "--sampler", sampler_name,
      "sampler profile, replacing the planner's: reference (ST-P3: a ~ U(-3, 7) m/s^2, 80 % of start speeds "
      "~ U(0, 15) m/s) or ego-speed (every candidate starts at the ego's speed, a ~ U(-3, 2) m/s^2); the two "
      "options below override single fields of it");
  std::optional<double> random_speed_probability;
  app.add_option(
         "--random-speed-probability", random_speed_probability,
         "sampler: share of candidates whose speed is drawn from U(0, 15) m/s instead of starting at the "
         "ego's speed (default: the profile's, 0.8 reference, 0 ego-speed)")
      ->check(CLI::Range(0.0, 1.0));
  std::vector<double> accel_range;
  app.add_option("--accel-range", accel_range,
                 "sampler: acceleration range MIN MAX in m/s^2 (default: the profile's, -3 7 reference, -3 2 "
                 "ego-speed)")
      ->expected(2);
  app.add_option(
         "--collision-penalty", planner_params.collision_penalty,
         "cost added per waypoint whose footprint covers a cell of forecast movable probability >= 0.5 "
         "(times the safety weight, outside the term clamp; default 1000, 0 = the reference cost)")
      ->check(CLI::NonNegativeNumber);
  app.add_option(
         "--unknown-road-cost", planner_params.unknown_road_cost,
         "road term of a footprint cell whose ground is unknown (never observed), as a fraction of an "
         "off-road cell's (default the planner's, " +
             std::to_string(planner_params.unknown_road_cost) + "; 1 = unknown counts as off-road)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option(
      "--footprint-ahead", planner_params.footprint_forward_offset,
      "planner: its ego footprint's centre this far ahead of the waypoint along the heading (m; default the "
      "planner's, 0)");
  app.add_option("--safety-extend-length", planner_params.safety_extend_length,
                 "learned planner's hard safety test: the collision metric's box lengthened by this at each "
                 "end (m; default the planner's, " +
                     std::to_string(planner_params.safety_extend_length) + ")")
      ->check(CLI::Range(0.0, 2.0));
  metrics::EgoFootprint metric_footprint;
  app.add_option(
      "--collision-box-ahead", metric_footprint.centre_ahead,
      "collision metric: the ego box's centre this far ahead of the waypoint along the heading (default "
      "0.5 m, as ST-P3 / UniAD evaluate; 0 = centred on the waypoint, occ4d's convention before)");
  app.add_flag("-v,--verbose", verbose,
               "one line per sequence and source: ego state, command, final planned vs "
               "expert position, costs");
  CLI11_PARSE(app, argc, argv);

  const auto profile = planner::plannerProfileFromName(planner_name);
  if (!profile) {
    std::fprintf(stderr, "occ4d-plan-eval: unknown --planner '%s' (learned, ego-speed, reference)\n",
                 planner_name.c_str());
    return 2;
  }
  planner::applyPlannerProfile(*profile, &planner_params);
  if (!sampler_name.empty()) {
    const auto sampler = planner::samplerProfileFromName(sampler_name);
    if (!sampler) {
      std::fprintf(stderr, "occ4d-plan-eval: unknown --sampler '%s' (reference, ego-speed)\n",
                   sampler_name.c_str());
      return 2;
    }
    planner::applySamplerProfile(*sampler, &planner_params);
  }
  if (random_speed_probability) planner_params.random_speed_probability = *random_speed_probability;
  if (!accel_range.empty()) {
    planner_params.accel_min = accel_range[0];
    planner_params.accel_max = accel_range[1];
  }
  if (const Status st = planner_params.isValid(); !st.ok()) {
    std::fprintf(stderr, "occ4d-plan-eval: %s\n", st.message.c_str());
    return 2;
  }
  std::vector<std::string> gt_sequences;
  if (!gt_dir.empty()) {
    const StatusOr<std::vector<std::string>> listed = sim::listSequences(gt_dir);
    if (!listed.ok()) {
      std::fprintf(stderr, "occ4d-plan-eval: --gt %s: %s\n", gt_dir.c_str(), listed.status().message.c_str());
      return 2;
    }
    for (const std::string& name : *listed) gt_sequences.push_back(gt_dir + "/" + name);
    n = int(gt_sequences.size());
  }
  // The set's sequences are read once up front when --gt is given (a recorded set is small); the
  // simulated ones are generated one at a time.
  auto sequenceAt = [&](const sim::SequenceParams& params, int i) -> StatusOr<sim::SequenceData> {
    if (gt_sequences.empty()) return sim::generateSequence(params, seed, uint64_t(i));
    StatusOr<sim::SequenceData> read = sim::readSequence(gt_sequences[size_t(i)]);
    if (!read.ok()) return read;
    if (read->future < 1 || !read->frameAt(-1) || !read->frameAt(0) ||
        int(read->ego_trajectory.size()) != read->future)
      return Status::error(
          "needs frames t = -1 and 0, at least one future frame and an ego trajectory over the future");
    return read;
  };
  sim::SequenceParams sp;
  sp.future = 6;
  if (perfect_observation) sp.observation.enabled = false;
  sp.observation.sensor = *sim::sensorFromName(sensor);
  if (!layout.empty()) {
    const auto l = sim::layoutFromName(layout);
    if (!l) {
      std::fprintf(stderr, "occ4d-plan-eval: unknown layout '%s' (straight, curve, intersection)\n",
                   layout.c_str());
      return 2;
    }
    sp.scene.layout = *l;
  }
  if (const Status st = sp.isValid(); !st.ok()) {
    std::fprintf(stderr, "occ4d-plan-eval: %s\n", st.message.c_str());
    return 2;
  }
  // The metric's step spacing: the set's own (every sequence of a set has the same).
  double dt = sp.dt;
  if (!gt_sequences.empty()) {
    const StatusOr<sim::SequenceData> first = sequenceAt(sp, 0);
    if (!first.ok()) {
      std::fprintf(stderr, "occ4d-plan-eval: %s: %s\n", gt_sequences[0].c_str(),
                   first.status().message.c_str());
      return 2;
    }
    dt = first->dt;
  }

  if (!learned_model.empty()) {
    if (const Status st = tools::installLearnedModelFile(learned_model); !st.ok()) {
      std::fprintf(stderr, "occ4d-plan-eval: --learned-model %s: %s\n", learned_model.c_str(),
                   st.message.c_str());
      return 2;
    }
  }
  std::vector<Source> evaluated;
  for (const std::string& name : sources) {
    for (const Source& s : evaluated)
      if (s.name() == name) {
        std::fprintf(stderr, "occ4d-plan-eval: --forecast %s given twice\n", name.c_str());
        return 2;
      }
    StatusOr<tools::LayerSource> layers = tools::makeLayerSource(name);
    if (!layers.ok()) {
      std::fprintf(stderr, "occ4d-plan-eval: --forecast %s: %s\n", name.c_str(),
                   layers.status().message.c_str());
      return 2;
    }
    evaluated.emplace_back(std::move(layers).value(), dt, metric_footprint);
  }

  std::shared_ptr<const planner::LearnedScorer> scorer;
  if (!learned_planner_model.empty() && planner_params.scorer != planner::Scorer::kLearned) {
    std::fprintf(stderr, "occ4d-plan-eval: --learned-planner-model needs --planner learned (got %s)\n",
                 planner_name.c_str());
    return 2;
  }
  if (!learned_planner_model.empty()) {
    StatusOr<std::string> bytes = tools::readModelFile(learned_planner_model);
    StatusOr<std::shared_ptr<const planner::LearnedScorer>> made =
        bytes.ok() ? planner::LearnedScorer::create(*bytes)
                   : StatusOr<std::shared_ptr<const planner::LearnedScorer>>(bytes.status());
    if (!made.ok()) {
      std::fprintf(stderr, "occ4d-plan-eval: --learned-planner-model %s: %s\n", learned_planner_model.c_str(),
                   made.status().message.c_str());
      return 2;
    }
    scorer = *std::move(made);
  }
  const planner::Planner plan(planner_params, scorer);
  std::optional<planner::CostWeights> request_weights;
  if (!weights.empty()) {
    request_weights =
        planner::CostWeights{weights[0], weights[1], weights[2], weights[3], weights[4], weights[5]};
    if (const Status st = request_weights->isValid(); !st.ok()) {
      std::fprintf(stderr, "occ4d-plan-eval: %s\n", st.message.c_str());
      return 2;
    }
  }
  const planner::CostWeights& used = request_weights ? *request_weights : plan.params().weights;
  metrics::PlanningAccumulator baseline(dt, metric_footprint);
  int failed = 0, baseline_collided_seqs = 0;
  double expert_distance_2s = 0.0;
  auto collidedAnywhere = [&metric_footprint](const metrics::Trajectory& t, const sim::SequenceData& seq,
                                              const std::vector<metrics::BevOccupancy>& bev) {
    for (uint8_t c : metrics::collisionsPerStep(t, seq.ego_trajectory, bev, metric_footprint).collided)
      if (c) return true;
    return false;
  };
  for (int i = 0; i < n; ++i) {
    StatusOr<sim::SequenceData> next = sequenceAt(sp, i);
    if (!next.ok()) {
      std::fprintf(stderr, "%s: %s\n", gt_sequences[size_t(i)].c_str(), next.status().message.c_str());
      ++failed;
      continue;
    }
    const sim::SequenceData seq = *std::move(next);
    const auto bev = tools::groundTruthBev(seq);
    const planner::EgoState ego = tools::egoState(seq);
    metrics::Trajectory straight;
    for (int j = 1; j <= seq.future; ++j) straight.push_back({ego.speed * j * seq.dt, 0.0});
    // Score every source on this sequence before any is added, so all rows count the same samples.
    std::vector<metrics::Trajectory> planned(evaluated.size());
    bool ok = true;
    for (size_t k = 0; k < evaluated.size() && ok; ++k) {
      Source& src = evaluated[k];
      const auto t0 = std::chrono::steady_clock::now();
      const auto scene = tools::sceneFor(src.layers, plan.params().grid, seq);
      if (!scene.ok()) {
        std::fprintf(stderr, "%s: %s\n", seq.name.c_str(), scene.status().message.c_str());
        ok = false;
        break;
      }
      planner::PlanRequest req;
      req.ego = ego;
      req.command = seq.command;
      req.weights = request_weights;
      const planner::PlanResult r = plan.plan(*scene, req);
      src.plan_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      ++src.planned;
      if (!r.status.ok()) {
        std::fprintf(stderr, "%s: %s: plan failed: %s\n", seq.name.c_str(), src.name().c_str(),
                     r.status.message.c_str());
        ok = false;
        break;
      }
      for (const planner::Waypoint& w : r.best.trajectory.waypoints) planned[k].push_back(w.p_ego);
      if (verbose) {
        const auto& c = r.best.cost;
        const auto coll = metrics::collisionsPerStep(planned[k], seq.ego_trajectory, bev, metric_footprint);
        std::string hits = collisionTimes(coll, seq.dt);
        if (!hits.empty()) hits += collisionCause(seq, r.best, planned[k], coll, metric_footprint);
        std::printf(
            "%s %-12s %-9s v0 %5.2f k %+.3f %-7s plan (%6.2f %+6.2f) expert (%6.2f %+6.2f)  safety %.2f "
            "headway %.2f road %.2f volume %.2f comfort %.2f progress %.2f%s\n",
            seq.name.c_str(), seq.layout.c_str(), src.name().c_str(), ego.speed, ego.curvature,
            std::string(commandName(seq.command)).c_str(), planned[k].back().x(), planned[k].back().y(),
            seq.ego_trajectory.back().x(), seq.ego_trajectory.back().y(), c.safety, c.headway, c.road,
            c.volume, c.comfort, c.progress, hits.c_str());
      }
    }
    if (verbose && ok) {
      const std::string hits = collisionTimes(
          metrics::collisionsPerStep(straight, seq.ego_trajectory, bev, metric_footprint), seq.dt);
      if (!hits.empty())
        std::printf("%s %-12s %-9s v0 %5.2f constant velocity, straight%s\n", seq.name.c_str(),
                    seq.layout.c_str(), "baseline", ego.speed, hits.c_str());
    }
    if (!ok) {
      ++failed;
      continue;
    }
    // Check every trajectory against the metric first so that a failure leaves all rows unchanged.
    metrics::PlanningAccumulator probe(dt, metric_footprint);
    Status valid = probe.add(straight, seq.ego_trajectory, bev);
    for (size_t k = 0; k < evaluated.size() && valid.ok(); ++k)
      valid = probe.add(planned[k], seq.ego_trajectory, bev);
    if (!valid.ok()) {
      std::fprintf(stderr, "%s: %s\n", seq.name.c_str(), valid.message.c_str());
      ++failed;
      continue;
    }
    // The probe above accepted every trajectory of this sequence.
    static_cast<void>(baseline.add(straight, seq.ego_trajectory, bev));
    if (collidedAnywhere(straight, seq, bev)) ++baseline_collided_seqs;
    expert_distance_2s += pathLength(seq.ego_trajectory, 2.0 / seq.dt);
    for (size_t k = 0; k < evaluated.size(); ++k) {
      static_cast<void>(evaluated[k].scores.add(planned[k], seq.ego_trajectory, bev));
      if (collidedAnywhere(planned[k], seq, bev)) ++evaluated[k].collided_sequences;
      evaluated[k].distance_2s += pathLength(planned[k], 2.0 / seq.dt);
    }
    std::fprintf(stderr, "\rocc4d-plan-eval: %d/%d sequences", i + 1, n);
  }
  std::fprintf(stderr, "\n");

  const metrics::PlanningScores b = baseline.scores();
  std::string names;
  for (const Source& s : evaluated) names += (names.empty() ? "" : ", ") + s.name();
  if (gt_sequences.empty())
    std::printf(
        "occ4d-plan-eval: %d simulated sequences (seed %llu%s%s), 6 steps x 0.5 s; layers from: %s%s\n",
        b.samples, (unsigned long long)seed, layout.empty() ? "" : ", layout ", layout.c_str(), names.c_str(),
        perfect_observation ? " (forecasters see the true past)" : "");
  else
    std::printf(
        "occ4d-plan-eval: %d sequences of %s, %d steps x %g s, the recorded ego trajectory as the expert; "
        "layers from: %s\n",
        b.samples, gt_dir.c_str(), int(b.l2_per_step.size()), dt, names.c_str());
  std::printf("  collision metric: ego box %g x %g m, centre %g m ahead of the waypoint along its heading\n",
              metric_footprint.length, metric_footprint.width, metric_footprint.centre_ahead);
  std::printf(
      "  planner: %s; sampler a ~ U(%g, %g) m/s^2, start speed ~ U(0, %g) m/s for %g %% of the candidates, "
      "else the "
      "ego's\n",
      (planner_name + " planner (scorer: " + std::string(planner::scorerName(planner_params.scorer)) + ")")
          .c_str(),
      planner_params.accel_min, planner_params.accel_max, planner_params.speed_max,
      100 * planner_params.random_speed_probability);
  std::printf("  weights: safety %g headway %g road %g volume %g comfort %g progress %g%s\n", used.safety,
              used.headway, used.road, used.volume, used.comfort, used.progress,
              request_weights ? "" : " (reference)");
  for (const Source& s : evaluated)
    std::printf(
        "  %-9s %.2f ms wall per sequence on average (forecast + cost maps + 1800 sampled, argmin over the "
        "command's 600)\n",
        s.name().c_str(), s.plan_ms / std::max(1, s.planned));
  auto label = [](const Source& s) {
    return std::string("occ4d planner, ") +
           (s.isOracle() ? std::string("oracle BEV") : s.name() + " forecast");
  };
  std::printf("\n  %-34s %-23s | %-5s   %-19s | %s\n", "method", "L2 (m) 1s    2s    3s", "Avg.",
              "Collision (%) 1s 2s 3s", "Avg.");
  std::vector<metrics::PlanningScores> scores;
  for (const Source& s : evaluated) scores.push_back(s.scores.scores());
  struct PaperRow {
    const char* name;
    double v[8];  // L2 1 s, 2 s, 3 s, avg; collision % 1 s, 2 s, 3 s, avg
  };
  using Horizon = metrics::HorizonValues metrics::PlanningScores::*;
  auto printProtocol = [&](const char* title, Horizon l2, Horizon collision,
                           std::initializer_list<PaperRow> paper) {
    std::printf("  %s\n", title);
    for (size_t k = 0; k < evaluated.size(); ++k)
      printRow(label(evaluated[k]), scores[k].*l2, scores[k].*collision);
    printRow("constant velocity, straight", b.*l2, b.*collision);
    for (const PaperRow& r : paper)
      printPaper(r.name, r.v[0], r.v[1], r.v[2], r.v[3], r.v[4], r.v[5], r.v[6], r.v[7]);
  };
  printProtocol("NoAvg (ST-P3 protocol)", &metrics::PlanningScores::l2_noavg,
                &metrics::PlanningScores::collision_noavg,
                {{"paper: Drive-OccWorld^P (nuScenes)", {0.32, 0.75, 1.49, 0.85, 0.05, 0.17, 0.64, 0.29}},
                 {"paper: UniAD", {0.48, 0.96, 1.65, 1.03, 0.05, 0.17, 0.71, 0.31}},
                 {"paper: ST-P3", {1.72, 3.26, 4.86, 3.28, 0.44, 1.08, 3.01, 1.51}}});
  printProtocol("TemAvg (UniAD protocol)", &metrics::PlanningScores::l2_temavg,
                &metrics::PlanningScores::collision_temavg,
                {{"paper: Drive-OccWorld^P (nuScenes)", {0.25, 0.44, 0.72, 0.47, 0.03, 0.08, 0.22, 0.11}},
                 {"paper: UniAD", {0.44, 0.67, 0.96, 0.69, 0.04, 0.08, 0.23, 0.12}},
                 {"paper: ST-P3", {1.33, 2.11, 2.90, 2.11, 0.23, 0.62, 1.27, 0.71}}});
  std::printf("\n  steps not counted because the ground-truth trajectory itself collides: %d\n",
              b.excluded_steps);
  std::printf("  sequences with a collision at some step: constant velocity %d of %d", baseline_collided_seqs,
              b.samples);
  for (const Source& s : evaluated) std::printf(", %s %d", s.name().c_str(), s.collided_sequences);
  std::printf("\n");
  // How far the plans go against the driver (a planner that slows for unobserved road plans short).
  if (b.samples > 0) {
    std::printf("  distance over the first 2 s, mean: expert %.2f m", expert_distance_2s / b.samples);
    for (const Source& s : evaluated)
      std::printf(", %s %.2f m (%+.0f %%)", s.name().c_str(), s.distance_2s / b.samples,
                  expert_distance_2s > 0 ? 100.0 * (s.distance_2s / expert_distance_2s - 1.0) : 0.0);
    std::printf("\n");
  }
  bool pass = failed == 0;
  for (size_t k = 0; k < evaluated.size(); ++k) {
    const Source& s = evaluated[k];
    const metrics::PlanningScores& sc = scores[k];
    if (s.isOracle()) {
      const bool ok = sc.collision_noavg.at3 <= max_collision_3s;
      std::printf("  oracle: collision at 3 s (NoAvg) %.3f %% vs bound %.3f %%: %s\n",
                  100 * sc.collision_noavg.at3, 100 * max_collision_3s, ok ? "PASS" : "FAIL");
      pass = pass && ok;
    } else {
      // With a forecast the bound is relative: fewer collisions than holding speed straight ahead.
      const bool ok = sc.collision_noavg.average() < b.collision_noavg.average() ||
                      (b.collision_noavg.average() == 0.0 && sc.collision_noavg.average() == 0.0);
      std::printf("  %s: average collision (NoAvg) %.2f %% vs constant velocity %.2f %%: %s\n",
                  s.name().c_str(), 100 * sc.collision_noavg.average(), 100 * b.collision_noavg.average(),
                  ok ? "beats the baseline" : "does NOT beat the baseline");
      pass = pass && ok;
    }
  }
  if (failed) std::printf("  %d sequences failed (see stderr)\n", failed);
  return pass ? 0 : 1;
}
