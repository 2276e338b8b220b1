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
#include <memory>
#include <optional>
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

/// What the command line asks for; the defaults are those --help shows.
struct EvalOptions {
  int n = 200;
  uint64_t seed = 1;
  std::string layout;
  double max_collision_3s = 0.001;
  bool verbose = false;
  bool perfect_observation = false;
  std::vector<double> weights;
  planner::PlannerParams planner_params;
  std::vector<std::string> sources{"oracle"};
  std::string gt_dir;
  std::string sensor = "voxel";
  std::string learned_model;
  std::string planner_name{planner::plannerProfileName(planner::kDefaultPlannerProfile)};
  std::string learned_planner_model;
  std::string sampler_name;
  std::optional<double> random_speed_probability;
  std::vector<double> accel_range;
  metrics::EgoFootprint metric_footprint;
};

void addOptions(CLI::App& app, EvalOptions& o) {
  app.add_option("--gt", o.gt_dir,
                 "plan on every sequence of this set directory (occ4d-sim -o or occ4d-import output; the "
                 "recorded ego "
                 "trajectory is the expert) instead of generating sequences; -n, --seed, --layout and "
                 "--no-observation-noise do not apply")
      ->check(CLI::ExistingDirectory);
  app.add_option("-n,--sequences", o.n, "number of simulated sequences")->check(CLI::Range(1, 100000));
  app.add_option("--seed", o.seed, "simulator set seed");
  app.add_option("--layout", o.layout, "straight | curve | intersection (default: the simulator's mix)");
  app.add_option(
      "-f,--forecast", o.sources,
      "where the future layers come from: oracle (ground truth) or a forecaster by name (kinematic, "
      "static, learned, learned-net); repeat to compare several on the same sequences (default: oracle)");
  app.add_option(
         "--sensor", o.sensor,
         "the simulated observations' sensor, as occ4d-sim --sensor: voxel (all ground seen), "
         "nuscenes32 or pandar64 (scan rings on the ground), nuscenes32-rays or pandar64-rays (ray cast)")
      ->check(CLI::IsMember(sim::sensorNames()))
      ->capture_default_str();
  app.add_flag("--no-observation-noise", o.perfect_observation,
               "forecasters see the ground truth of the past instead of the observation model's output");
  app.add_option("--learned-model", o.learned_model,
                 "ONNX model (e.g. one model/learned/train.py wrote) for -f learned / learned-net, "
                 "instead of the built-in one");
  app.add_option(
      "--max-collision-3s", o.max_collision_3s,
      "pass bound on the NoAvg collision rate at 3 s with oracle layers (when oracle is a source)");
  app.add_option(
         "--weights", o.weights,
         "per-request cost weights safety headway road volume comfort progress (default: the reference)")
      ->expected(6);
  app.add_option("--planner", o.planner_name,
                 "planner: learned (ego-speed sampler, the learned scorer among the candidates that pass the "
                 "hard safety test), ego-speed or reference (cost argmin with that sampler); default the "
                 "server's default, " +
                     o.planner_name);
  app.add_option(
      "--learned-planner-model", o.learned_planner_model,
      "ONNX scorer (e.g. one model/learned_planner/train.py wrote) for --planner learned, instead of "
      "the built-in one");
  app.add_option(
      "--sampler", o.sampler_name,
      "sampler profile, replacing the planner's: reference (ST-P3: a ~ U(-3, 7) m/s^2, 80 % of start speeds "
      "~ U(0, 15) m/s) or ego-speed (every candidate starts at the ego's speed, a ~ U(-3, 2) m/s^2); the two "
      "options below override single fields of it");
  app.add_option(
         "--random-speed-probability", o.random_speed_probability,
         "sampler: share of candidates whose speed is drawn from U(0, 15) m/s instead of starting at the "
         "ego's speed (default: the profile's, 0.8 reference, 0 ego-speed)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--accel-range", o.accel_range,
                 "sampler: acceleration range MIN MAX in m/s^2 (default: the profile's, -3 7 reference, -3 2 "
                 "ego-speed)")
      ->expected(2);
  planner::PlannerParams& pp = o.planner_params;
  app.add_option(
         "--collision-penalty", pp.collision_penalty,
         "cost added per waypoint whose footprint covers a cell of forecast movable probability >= 0.5 "
         "(times the safety weight, outside the term clamp; default 1000, 0 = the reference cost)")
      ->check(CLI::NonNegativeNumber);
  app.add_option(
         "--unknown-road-cost", pp.unknown_road_cost,
         "road term of a footprint cell whose ground is unknown (never observed), as a fraction of an "
         "off-road cell's (default the planner's, " +
             std::to_string(pp.unknown_road_cost) + "; 1 = unknown counts as off-road)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option(
      "--footprint-ahead", pp.footprint_forward_offset,
      "planner: its ego footprint's centre this far ahead of the waypoint along the heading (m; default the "
      "planner's, 0)");
  app.add_option("--safety-extend-length", pp.safety_extend_length,
                 "learned planner's hard safety test: the collision metric's box lengthened by this at each "
                 "end (m; default the planner's, " +
                     std::to_string(pp.safety_extend_length) + ")")
      ->check(CLI::Range(0.0, 2.0));
  app.add_option(
      "--collision-box-ahead", o.metric_footprint.centre_ahead,
      "collision metric: the ego box's centre this far ahead of the waypoint along the heading (default "
      "0.5 m, as ST-P3 / UniAD evaluate; 0 = centred on the waypoint, occ4d's convention before)");
  app.add_flag("-v,--verbose", o.verbose,
               "one line per sequence and source: ego state, command, final planned vs "
               "expert position, costs");
}

/// A set-up error: its reason, exit code 2.
int setupError(const Status& why) {
  std::fprintf(stderr, "occ4d-plan-eval: %s\n", why.message.c_str());
  return 2;
}

/// The planner's parameters: --planner's profile, then --sampler's, then the single sampler fields
/// given, in that order (each overrides the one before); or why they make no valid planner.
Status applyPlannerOptions(EvalOptions& o) {
  const auto profile = planner::plannerProfileFromName(o.planner_name);
  if (!profile)
    return Status::error("unknown --planner '" + o.planner_name + "' (learned, ego-speed, reference)");
  planner::applyPlannerProfile(*profile, &o.planner_params);
  if (!o.sampler_name.empty()) {
    const auto sampler = planner::samplerProfileFromName(o.sampler_name);
    if (!sampler) return Status::error("unknown --sampler '" + o.sampler_name + "' (reference, ego-speed)");
    planner::applySamplerProfile(*sampler, &o.planner_params);
  }
  if (o.random_speed_probability) o.planner_params.random_speed_probability = *o.random_speed_probability;
  if (!o.accel_range.empty()) {
    o.planner_params.accel_min = o.accel_range[0];
    o.planner_params.accel_max = o.accel_range[1];
  }
  return o.planner_params.isValid();
}

/// The sequences planned on: simulated (generated one at a time from the set seed), or those of a
/// set directory (--gt), each read when its turn comes and checked for what the evaluation needs.
struct SequenceSet {
  sim::SequenceParams params;  ///< the simulator's (when simulated)
  uint64_t seed = 1;
  std::vector<std::string> paths;  ///< the set's sequence directories; empty when simulated
  int count = 0;

  bool simulated() const { return paths.empty(); }

  StatusOr<sim::SequenceData> at(int i) const {
    if (simulated()) return sim::generateSequence(params, seed, uint64_t(i));
    StatusOr<sim::SequenceData> read = sim::readSequence(paths[size_t(i)]);
    if (!read.ok()) return read;
    if (read->future < 1 || !read->frameAt(-1) || !read->frameAt(0) ||
        int(read->ego_trajectory.size()) != read->future)
      return Status::error(
          "needs frames t = -1 and 0, at least one future frame and an ego trajectory over the future");
    return read;
  }
};

/// The sequences of --gt, or -n simulated ones from --seed, --layout, --sensor and
/// --no-observation-noise (6 future steps); or why not.
StatusOr<SequenceSet> makeSequenceSet(const EvalOptions& o) {
  SequenceSet set;
  set.seed = o.seed;
  set.count = o.n;
  if (!o.gt_dir.empty()) {
    const StatusOr<std::vector<std::string>> listed = sim::listSequences(o.gt_dir);
    if (!listed.ok()) return Status::error("--gt " + o.gt_dir + ": " + listed.status().message);
    for (const std::string& name : *listed) set.paths.push_back(o.gt_dir + "/" + name);
    set.count = int(set.paths.size());
  }
  sim::SequenceParams& sp = set.params;
  sp.future = 6;
  if (o.perfect_observation) sp.observation.enabled = false;
  sp.observation.sensor = *sim::sensorFromName(o.sensor);
  if (!o.layout.empty()) {
    const auto l = sim::layoutFromName(o.layout);
    if (!l) return Status::error("unknown layout '" + o.layout + "' (straight, curve, intersection)");
    sp.scene.layout = *l;
  }
  if (const Status st = sp.isValid(); !st.ok()) return st;
  return set;
}

/// The metric's step spacing: the simulator's, or the set's own (every sequence of a set has the
/// same, so the first one's).
StatusOr<double> metricStepSpacing(const SequenceSet& set) {
  if (set.simulated()) return set.params.dt;
  const StatusOr<sim::SequenceData> first = set.at(0);
  if (!first.ok()) return Status::error(set.paths[0] + ": " + first.status().message);
  return first->dt;
}

/// One Source per -f name, in the order given; or why a name is no source (or is given twice).
StatusOr<std::vector<Source>> makeSources(const EvalOptions& o, double dt) {
  std::vector<Source> sources;
  for (const std::string& name : o.sources) {
    for (const Source& s : sources)
      if (s.name() == name) return Status::error("--forecast " + name + " given twice");
    StatusOr<tools::LayerSource> layers = tools::makeLayerSource(name);
    if (!layers.ok()) return Status::error("--forecast " + name + ": " + layers.status().message);
    sources.emplace_back(std::move(layers).value(), dt, o.metric_footprint);
  }
  return sources;
}

/// The --learned-planner-model scorer (null without one: the planner's built-in), or why not.
StatusOr<std::shared_ptr<const planner::LearnedScorer>> loadLearnedScorer(const EvalOptions& o) {
  using Scorer = std::shared_ptr<const planner::LearnedScorer>;
  if (o.learned_planner_model.empty()) return Scorer();
  if (o.planner_params.scorer != planner::Scorer::kLearned)
    return Status::error("--learned-planner-model needs --planner learned (got " + o.planner_name + ")");
  StatusOr<std::string> bytes = tools::readModelFile(o.learned_planner_model);
  StatusOr<Scorer> made =
      bytes.ok() ? planner::LearnedScorer::create(*bytes) : StatusOr<Scorer>(bytes.status());
  if (!made.ok())
    return Status::error("--learned-planner-model " + o.learned_planner_model + ": " + made.status().message);
  return made;
}

/// The --weights of every request (none: the planner's reference weights), or why they are invalid.
StatusOr<std::optional<planner::CostWeights>> requestWeights(const std::vector<double>& w) {
  if (w.empty()) return std::optional<planner::CostWeights>();
  const planner::CostWeights weights{w[0], w[1], w[2], w[3], w[4], w[5]};
  if (const Status st = weights.isValid(); !st.ok()) return st;
  return std::optional<planner::CostWeights>(weights);
}

/// What every sequence of a run is planned and scored with.
struct EvalSetup {
  const planner::Planner& plan;
  std::optional<planner::CostWeights> request_weights;
  metrics::EgoFootprint footprint;  ///< the collision metric's
  double dt;                        ///< the metric's step spacing
  bool verbose;
};

/// The run's scores so far: every source's (in Source) and the constant-velocity baseline's, over
/// the sequences on which every trajectory scored, and the sequences that failed.
struct Tally {
  std::vector<Source> sources;
  metrics::PlanningAccumulator baseline;
  int failed = 0;
  int baseline_collided_sequences = 0;
  double expert_distance_2s = 0.0;
  Tally(std::vector<Source> s, double dt, const metrics::EgoFootprint& fp)
      : sources(std::move(s)), baseline(dt, fp) {}
};

/// The baseline: the present speed held straight ahead over the future steps.
metrics::Trajectory constantVelocityStraight(const planner::EgoState& ego, const sim::SequenceData& seq) {
  metrics::Trajectory straight;
  for (int j = 1; j <= seq.future; ++j) straight.push_back({ego.speed * j * seq.dt, 0.0});
  return straight;
}

/// Whether `t` collides with ground-truth movables at some counted step.
bool collidesAtSomeStep(const metrics::Trajectory& t, const sim::SequenceData& seq,
                        const std::vector<metrics::BevOccupancy>& bev, const metrics::EgoFootprint& fp) {
  for (uint8_t c : metrics::collisionsPerStep(t, seq.ego_trajectory, bev, fp).collided)
    if (c) return true;
  return false;
}

/// -v: one source's plan on one sequence: ego state, command, final planned vs expert position,
/// the costs, and when and why it collides.
void printPlanLine(const sim::SequenceData& seq, const Source& src, const planner::EgoState& ego,
                   const planner::PlanResult& r, const metrics::Trajectory& planned,
                   const std::vector<metrics::BevOccupancy>& bev, const metrics::EgoFootprint& fp) {
  const auto& c = r.best.cost;
  const auto coll = metrics::collisionsPerStep(planned, seq.ego_trajectory, bev, fp);
  std::string hits = collisionTimes(coll, seq.dt);
  if (!hits.empty()) hits += collisionCause(seq, r.best, planned, coll, fp);
  std::printf(
      "%s %-12s %-9s v0 %5.2f k %+.3f %-7s plan (%6.2f %+6.2f) expert (%6.2f %+6.2f)  safety %.2f "
      "headway %.2f road %.2f volume %.2f comfort %.2f progress %.2f%s\n",
      seq.name.c_str(), seq.layout.c_str(), src.name().c_str(), ego.speed, ego.curvature,
      std::string(commandName(seq.command)).c_str(), planned.back().x(), planned.back().y(),
      seq.ego_trajectory.back().x(), seq.ego_trajectory.back().y(), c.safety, c.headway, c.road, c.volume,
      c.comfort, c.progress, hits.c_str());
}

/// -v: the baseline's line, when it collides.
void printBaselineCollisions(const sim::SequenceData& seq, const planner::EgoState& ego,
                             const metrics::Trajectory& straight,
                             const std::vector<metrics::BevOccupancy>& bev, const metrics::EgoFootprint& fp) {
  const std::string hits =
      collisionTimes(metrics::collisionsPerStep(straight, seq.ego_trajectory, bev, fp), seq.dt);
  if (!hits.empty())
    std::printf("%s %-12s %-9s v0 %5.2f constant velocity, straight%s\n", seq.name.c_str(),
                seq.layout.c_str(), "baseline", ego.speed, hits.c_str());
}

/// The planner's trajectory for `seq` on `src`'s layers (its time added to the source's), or
/// nothing when the layers or the plan fail (why on stderr).
std::optional<metrics::Trajectory> planWithSource(Source& src, const EvalSetup& setup,
                                                  const sim::SequenceData& seq, const planner::EgoState& ego,
                                                  const std::vector<metrics::BevOccupancy>& bev) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto scene = tools::sceneFor(src.layers, setup.plan.params().grid, seq);
  if (!scene.ok()) {
    std::fprintf(stderr, "%s: %s\n", seq.name.c_str(), scene.status().message.c_str());
    return std::nullopt;
  }
  planner::PlanInput req;
  req.ego = ego;
  req.command = seq.command;
  req.weights = setup.request_weights;
  const planner::PlanResult r = setup.plan.plan(*scene, req);
  src.plan_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ++src.planned;
  if (!r.status.ok()) {
    std::fprintf(stderr, "%s: %s: plan failed: %s\n", seq.name.c_str(), src.name().c_str(),
                 r.status.message.c_str());
    return std::nullopt;
  }
  metrics::Trajectory planned;
  for (const planner::Waypoint& w : r.best.trajectory.waypoints) planned.push_back(w.p_ego);
  if (setup.verbose) printPlanLine(seq, src, ego, r, planned, bev, setup.footprint);
  return planned;
}

/// Whether the metric takes the baseline and every plan of this sequence, checked on a scratch
/// accumulator first so that a failure leaves all rows unchanged.
Status metricAccepts(const metrics::Trajectory& straight, const std::vector<metrics::Trajectory>& planned,
                     const sim::SequenceData& seq, const std::vector<metrics::BevOccupancy>& bev,
                     const EvalSetup& setup) {
  metrics::PlanningAccumulator probe(setup.dt, setup.footprint);
  Status valid = probe.add(straight, seq.ego_trajectory, bev);
  for (size_t k = 0; k < planned.size() && valid.ok(); ++k)
    valid = probe.add(planned[k], seq.ego_trajectory, bev);
  return valid;
}

/// Adds the baseline and every plan of a sequence the metric accepted to the tally.
void addSequenceScores(Tally& tally, const metrics::Trajectory& straight,
                       const std::vector<metrics::Trajectory>& planned, const sim::SequenceData& seq,
                       const std::vector<metrics::BevOccupancy>& bev, const metrics::EgoFootprint& fp) {
  // metricAccepts has accepted every trajectory of this sequence.
  static_cast<void>(tally.baseline.add(straight, seq.ego_trajectory, bev));
  if (collidesAtSomeStep(straight, seq, bev, fp)) ++tally.baseline_collided_sequences;
  tally.expert_distance_2s += pathLength(seq.ego_trajectory, 2.0 / seq.dt);
  for (size_t k = 0; k < tally.sources.size(); ++k) {
    Source& src = tally.sources[k];
    static_cast<void>(src.scores.add(planned[k], seq.ego_trajectory, bev));
    if (collidesAtSomeStep(planned[k], seq, bev, fp)) ++src.collided_sequences;
    src.distance_2s += pathLength(planned[k], 2.0 / seq.dt);
  }
}

/// Plans `seq` on every source and scores the plans and the baseline; false (why on stderr) when a
/// source fails or the metric refuses a trajectory, and then nothing is scored.
bool evaluateSequence(Tally& tally, const EvalSetup& setup, const sim::SequenceData& seq) {
  const auto bev = tools::groundTruthBev(seq);
  const planner::EgoState ego = tools::egoState(seq);
  const metrics::Trajectory straight = constantVelocityStraight(ego, seq);
  // Every source plans this sequence before any is scored, so all rows count the same samples.
  std::vector<metrics::Trajectory> planned;
  for (Source& src : tally.sources) {
    std::optional<metrics::Trajectory> t = planWithSource(src, setup, seq, ego, bev);
    if (!t) return false;
    planned.push_back(*std::move(t));
  }
  if (setup.verbose) printBaselineCollisions(seq, ego, straight, bev, setup.footprint);
  if (const Status valid = metricAccepts(straight, planned, seq, bev, setup); !valid.ok()) {
    std::fprintf(stderr, "%s: %s\n", seq.name.c_str(), valid.message.c_str());
    return false;
  }
  addSequenceScores(tally, straight, planned, seq, bev, setup.footprint);
  return true;
}

/// Every sequence of the set through evaluateSequence, with a progress line on stderr.
void evaluateSequences(Tally& tally, const EvalSetup& setup, const SequenceSet& set) {
  for (int i = 0; i < set.count; ++i) {
    StatusOr<sim::SequenceData> next = set.at(i);
    if (!next.ok()) {
      std::fprintf(stderr, "%s: %s\n", set.paths[size_t(i)].c_str(), next.status().message.c_str());
      ++tally.failed;
      continue;
    }
    if (!evaluateSequence(tally, setup, *next)) {
      ++tally.failed;
      continue;
    }
    std::fprintf(stderr, "\rocc4d-plan-eval: %d/%d sequences", i + 1, set.count);
  }
  std::fprintf(stderr, "\n");
}

/// The report's head: what was planned on, the collision metric, the planner, its weights and
/// each source's time per sequence.
void printRunSettings(const EvalOptions& o, const SequenceSet& set, const EvalSetup& setup,
                      const Tally& tally, const metrics::PlanningScores& b) {
  std::string names;
  for (const Source& s : tally.sources) names += (names.empty() ? "" : ", ") + s.name();
  if (set.simulated())
    std::printf(
        "occ4d-plan-eval: %d simulated sequences (seed %llu%s%s), 6 steps x 0.5 s; layers from: %s%s\n",
        b.samples, (unsigned long long)o.seed, o.layout.empty() ? "" : ", layout ", o.layout.c_str(),
        names.c_str(), o.perfect_observation ? " (forecasters see the true past)" : "");
  else
    std::printf(
        "occ4d-plan-eval: %d sequences of %s, %d steps x %g s, the recorded ego trajectory as the expert; "
        "layers from: %s\n",
        b.samples, o.gt_dir.c_str(), int(b.l2_per_step.size()), setup.dt, names.c_str());
  const metrics::EgoFootprint& fp = setup.footprint;
  std::printf("  collision metric: ego box %g x %g m, centre %g m ahead of the waypoint along its heading\n",
              fp.length, fp.width, fp.centre_ahead);
  const planner::PlannerParams& pp = o.planner_params;
  std::printf(
      "  planner: %s; sampler a ~ U(%g, %g) m/s^2, start speed ~ U(0, %g) m/s for %g %% of the candidates, "
      "else the "
      "ego's\n",
      (o.planner_name + " planner (scorer: " + std::string(planner::scorerName(pp.scorer)) + ")").c_str(),
      pp.accel_min, pp.accel_max, pp.speed_max, 100 * pp.random_speed_probability);
  const planner::CostWeights& used =
      setup.request_weights ? *setup.request_weights : setup.plan.params().weights;
  std::printf("  weights: safety %g headway %g road %g volume %g comfort %g progress %g%s\n", used.safety,
              used.headway, used.road, used.volume, used.comfort, used.progress,
              setup.request_weights ? "" : " (reference)");
  for (const Source& s : tally.sources)
    std::printf(
        "  %-9s %.2f ms wall per sequence on average (forecast + cost maps + 1800 sampled, argmin over the "
        "command's 600)\n",
        s.name().c_str(), s.plan_ms / std::max(1, s.planned));
}

/// A row of the paper's Table 4, printed beside ours for context.
struct PaperRow {
  const char* name;
  double v[8];  // L2 1 s, 2 s, 3 s, avg; collision % 1 s, 2 s, 3 s, avg
};
using Horizon = metrics::HorizonValues metrics::PlanningScores::*;

/// One protocol's table: every source, the baseline, then the paper's rows.
void printProtocol(const char* title, Horizon l2, Horizon collision, std::initializer_list<PaperRow> paper,
                   const std::vector<Source>& sources, const std::vector<metrics::PlanningScores>& scores,
                   const metrics::PlanningScores& b) {
  std::printf("  %s\n", title);
  for (size_t k = 0; k < sources.size(); ++k) {
    const Source& s = sources[k];
    const std::string label =
        std::string("occ4d planner, ") + (s.isOracle() ? std::string("oracle BEV") : s.name() + " forecast");
    printRow(label, scores[k].*l2, scores[k].*collision);
  }
  printRow("constant velocity, straight", b.*l2, b.*collision);
  for (const PaperRow& r : paper)
    printPaper(r.name, r.v[0], r.v[1], r.v[2], r.v[3], r.v[4], r.v[5], r.v[6], r.v[7]);
}

/// Table 4 under both protocols (ST-P3's NoAvg and UniAD's TemAvg).
void printProtocolTables(const std::vector<Source>& sources,
                         const std::vector<metrics::PlanningScores>& scores,
                         const metrics::PlanningScores& b) {
  std::printf("\n  %-34s %-23s | %-5s   %-19s | %s\n", "method", "L2 (m) 1s    2s    3s", "Avg.",
              "Collision (%) 1s 2s 3s", "Avg.");
  printProtocol("NoAvg (ST-P3 protocol)", &metrics::PlanningScores::l2_noavg,
                &metrics::PlanningScores::collision_noavg,
                {{"paper: Drive-OccWorld^P (nuScenes)", {0.32, 0.75, 1.49, 0.85, 0.05, 0.17, 0.64, 0.29}},
                 {"paper: UniAD", {0.48, 0.96, 1.65, 1.03, 0.05, 0.17, 0.71, 0.31}},
                 {"paper: ST-P3", {1.72, 3.26, 4.86, 3.28, 0.44, 1.08, 3.01, 1.51}}},
                sources, scores, b);
  printProtocol("TemAvg (UniAD protocol)", &metrics::PlanningScores::l2_temavg,
                &metrics::PlanningScores::collision_temavg,
                {{"paper: Drive-OccWorld^P (nuScenes)", {0.25, 0.44, 0.72, 0.47, 0.03, 0.08, 0.22, 0.11}},
                 {"paper: UniAD", {0.44, 0.67, 0.96, 0.69, 0.04, 0.08, 0.23, 0.12}},
                 {"paper: ST-P3", {1.33, 2.11, 2.90, 2.11, 0.23, 0.62, 1.27, 0.71}}},
                sources, scores, b);
}

/// Excluded steps, sequences that collide anywhere, and how far the plans go against the driver
/// (a planner that slows for unobserved road plans short).
void printCollisionAndDistanceSummary(const Tally& tally, const metrics::PlanningScores& b) {
  std::printf("\n  steps not counted because the ground-truth trajectory itself collides: %d\n",
              b.excluded_steps);
  std::printf("  sequences with a collision at some step: constant velocity %d of %d",
              tally.baseline_collided_sequences, b.samples);
  for (const Source& s : tally.sources) std::printf(", %s %d", s.name().c_str(), s.collided_sequences);
  std::printf("\n");
  if (b.samples > 0) {
    const double expert = tally.expert_distance_2s;
    std::printf("  distance over the first 2 s, mean: expert %.2f m", expert / b.samples);
    for (const Source& s : tally.sources)
      std::printf(", %s %.2f m (%+.0f %%)", s.name().c_str(), s.distance_2s / b.samples,
                  expert > 0 ? 100.0 * (s.distance_2s / expert - 1.0) : 0.0);
    std::printf("\n");
  }
}

/// Each source's pass/fail line; whether all pass and no sequence failed. The oracle's bound is
/// absolute (--max-collision-3s); a forecast's is relative: fewer collisions than holding speed
/// straight ahead.
bool printVerdicts(const Tally& tally, const std::vector<metrics::PlanningScores>& scores,
                   const metrics::PlanningScores& b, double max_collision_3s) {
  bool pass = tally.failed == 0;
  for (size_t k = 0; k < tally.sources.size(); ++k) {
    const Source& s = tally.sources[k];
    const metrics::PlanningScores& sc = scores[k];
    if (s.isOracle()) {
      const bool ok = sc.collision_noavg.at3 <= max_collision_3s;
      std::printf("  oracle: collision at 3 s (NoAvg) %.3f %% vs bound %.3f %%: %s\n",
                  100 * sc.collision_noavg.at3, 100 * max_collision_3s, ok ? "PASS" : "FAIL");
      pass = pass && ok;
    } else {
      const bool ok = sc.collision_noavg.average() < b.collision_noavg.average() ||
                      (b.collision_noavg.average() == 0.0 && sc.collision_noavg.average() == 0.0);
      std::printf("  %s: average collision (NoAvg) %.2f %% vs constant velocity %.2f %%: %s\n",
                  s.name().c_str(), 100 * sc.collision_noavg.average(), 100 * b.collision_noavg.average(),
                  ok ? "beats the baseline" : "does NOT beat the baseline");
      pass = pass && ok;
    }
  }
  if (tally.failed) std::printf("  %d sequences failed (see stderr)\n", tally.failed);
  return pass;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "occ4d-plan-eval: the planner on simulated sequences, with oracle or forecast BEV layers (Table 4)"};
  EvalOptions o;
  addOptions(app, o);
  CLI11_PARSE(app, argc, argv);

  if (const Status st = applyPlannerOptions(o); !st.ok()) return setupError(st);
  const StatusOr<SequenceSet> set = makeSequenceSet(o);
  if (!set.ok()) return setupError(set.status());
  const StatusOr<double> dt = metricStepSpacing(*set);
  if (!dt.ok()) return setupError(dt.status());
  if (!o.learned_model.empty())
    if (const Status st = tools::installLearnedModelFile(o.learned_model); !st.ok())
      return setupError(Status::error("--learned-model " + o.learned_model + ": " + st.message));
  StatusOr<std::vector<Source>> sources = makeSources(o, *dt);
  if (!sources.ok()) return setupError(sources.status());
  const StatusOr<std::shared_ptr<const planner::LearnedScorer>> scorer = loadLearnedScorer(o);
  if (!scorer.ok()) return setupError(scorer.status());
  const planner::Planner plan(o.planner_params, *scorer);
  const StatusOr<std::optional<planner::CostWeights>> weights = requestWeights(o.weights);
  if (!weights.ok()) return setupError(weights.status());

  const EvalSetup setup{plan, *weights, o.metric_footprint, *dt, o.verbose};
  Tally tally(*std::move(sources), *dt, o.metric_footprint);
  evaluateSequences(tally, setup, *set);

  const metrics::PlanningScores b = tally.baseline.scores();
  std::vector<metrics::PlanningScores> scores;
  for (const Source& s : tally.sources) scores.push_back(s.scores.scores());
  printRunSettings(o, *set, setup, tally, b);
  printProtocolTables(tally.sources, scores, b);
  printCollisionAndDistanceSummary(tally, b);
  return printVerdicts(tally, scores, b, o.max_collision_3s) ? 0 : 1;
}
