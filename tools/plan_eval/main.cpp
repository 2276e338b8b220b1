// occ4d-plan-eval: open-loop planning on simulated sequences, Drive-OccWorld Table 4 style.
//
//   occ4d-plan-eval -n 300 --seed 1
//
// Per sequence (tools/sim, 0.5 s steps, 6 future steps = 3 s) the planner gets oracle BEV layers
// (the ground-truth future occupancy, rasterised with rasterizeOccupancy: inflated movable boxes
// as movable, driveable-surface voxels as road, every non-ground voxel as volume), the ego's
// present speed and curvature (from its last two poses) and ST-P3's command (from the
// ground-truth trajectory, as in the paper). Its trajectory is scored against the ground-truth
// ego trajectory with model/metrics (L2, collision of the ego footprint with ground-truth movable
// occupancy, not counting steps where the ground truth itself collides), beside a baseline that
// holds the present speed straight ahead. The paper's figures are printed beside for reference:
// they are on nuScenes with learned forecasts, so they are context, not a like-for-like match.

#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "occ4d/metrics/planning.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/sim/sequence.hpp"

using namespace occ4d;

namespace {

// The oracle layer j: ground-truth semantics (road, volume) and inflated movable labels.
planner::BevLayer oracleLayer(const planner::BevGrid& bev, const sim::SequenceData& seq, int j) {
  const sim::FrameData& f = *seq.frameAt(j);
  OccupancyGrid occ;
  occ.voxels.reserve(f.semantics.size() + f.movable.size());
  for (const sim::SemanticVoxel& v : f.semantics) {
    VoxelReport r;
    r.index = v.index;
    r.cls = v.label;
    occ.voxels.push_back(r);
  }
  for (const sim::MovableLabel& m : f.movable) {
    VoxelReport r;
    r.index = m.index;
    r.cls = m.cls;
    occ.voxels.push_back(r);
  }
  return planner::rasterizeOccupancy(bev, j * seq.dt, seq.grid, occ);
}

// Present speed and curvature from the poses at t = -1 and t = 0 (the ego status ST-P3's sampler
// starts from).
planner::EgoState egoState(const sim::SequenceData& seq) {
  const sim::FrameData* prev = seq.frameAt(-1);
  const sim::FrameData* now = seq.frameAt(0);
  planner::EgoState e;
  if (!prev || !now) return e;
  const Eigen::Isometry3d T_now_prev = now->T_world_ego.inverse() * prev->T_world_ego;
  const Eigen::Vector2d d = -T_now_prev.translation().head<2>();
  const double yaw = -std::atan2(T_now_prev.linear()(1, 0), T_now_prev.linear()(0, 0));
  e.speed = d.norm() / seq.dt;
  e.curvature = d.norm() > 1e-3 ? std::clamp(2.0 * std::sin(0.5 * yaw) / d.norm(), -1.0, 1.0) : 0.0;
  return e;
}

std::vector<metrics::BevOccupancy> groundTruthBev(const sim::SequenceData& seq) {
  std::vector<metrics::BevOccupancy> bev;
  for (int j = 1; j <= seq.future; ++j) {
    std::vector<uint32_t> occupied;
    for (const sim::MovableLabel& m : seq.frameAt(j)->movable)
      if (isMovableClass(m.cls)) occupied.push_back(m.index);
    bev.push_back(metrics::bevFromVoxels(seq.grid, occupied));
  }
  return bev;
}

void printRow(const char* name, const metrics::HorizonValues& l2, const metrics::HorizonValues& col) {
  std::printf("  %-34s %5.2f %5.2f %5.2f | %5.2f   %5.2f %5.2f %5.2f | %5.2f\n", name, l2.at1, l2.at2, l2.at3,
              l2.average(), 100 * col.at1, 100 * col.at2, 100 * col.at3, 100 * col.average());
}
void printPaper(const char* name, double a, double b, double c, double d, double e, double f, double g, double h) {
  std::printf("  %-34s %5.2f %5.2f %5.2f | %5.2f   %5.2f %5.2f %5.2f | %5.2f\n", name, a, b, c, d, e, f, g, h);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"occ4d-plan-eval: the planner on oracle BEV layers of simulated sequences (Table 4)"};
  int n = 200;
  uint64_t seed = 1;
  std::string layout;
  double max_collision_3s = 0.001;
  bool verbose = false;
  std::vector<double> weights;
  app.add_option("-n,--sequences", n, "number of simulated sequences")->check(CLI::Range(1, 100000));
  app.add_option("--seed", seed, "simulator set seed");
  app.add_option("--layout", layout, "straight | curve | intersection (default: the simulator's mix)");
  app.add_option("--max-collision-3s", max_collision_3s, "pass bound on the planner's NoAvg collision rate at 3 s");
  app.add_option("--weights", weights,
                 "per-request cost weights safety headway road volume comfort progress (default: the reference)")
      ->expected(6);
  app.add_flag("-v,--verbose", verbose, "one line per sequence: ego state, command, final planned vs expert position, costs");
  CLI11_PARSE(app, argc, argv);

  sim::SequenceParams sp;
  sp.future = 6;
  if (!layout.empty()) {
    const auto l = sim::layoutFromName(layout);
    if (!l) {
      std::fprintf(stderr, "occ4d-plan-eval: unknown layout '%s'\n", layout.c_str());
      return 2;
    }
    sp.scene.layout = *l;
  }
  std::string why;
  if (!sp.isValid(&why)) {
    std::fprintf(stderr, "occ4d-plan-eval: %s\n", why.c_str());
    return 2;
  }

  const planner::Planner plan;
  std::optional<planner::CostWeights> request_weights;
  if (!weights.empty()) {
    request_weights = planner::CostWeights{weights[0], weights[1], weights[2], weights[3], weights[4], weights[5]};
    if (!request_weights->isValid(&why)) {
      std::fprintf(stderr, "occ4d-plan-eval: %s\n", why.c_str());
      return 2;
    }
  }
  const planner::CostWeights& used = request_weights ? *request_weights : plan.params().weights;
  metrics::PlanningAccumulator ours(sp.dt), baseline(sp.dt), expert(sp.dt);
  int failed = 0, ours_collided_seqs = 0;
  double plan_ms = 0.0;
  for (int i = 0; i < n; ++i) {
    const sim::SequenceData seq = sim::generateSequence(sp, seed, uint64_t(i));
    planner::PlanningScene scene;
    scene.grid = plan.params().grid;
    for (int j = 1; j <= seq.future; ++j) scene.layers.push_back(oracleLayer(scene.grid, seq, j));
    planner::PlanRequest req;
    req.ego = egoState(seq);
    req.command = seq.command;
    req.weights = request_weights;
    const auto t0 = std::chrono::steady_clock::now();
    const planner::PlanResult r = plan.plan(scene, req);
    plan_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!r.ok) {
      std::fprintf(stderr, "%s: plan failed: %s\n", seq.name.c_str(), r.error.c_str());
      ++failed;
      continue;
    }
    metrics::Trajectory planned, straight;
    for (const planner::Waypoint& w : r.best.trajectory.waypoints) planned.push_back(w.p_ego);
    for (int j = 1; j <= seq.future; ++j) straight.push_back({req.ego.speed * j * seq.dt, 0.0});
    const auto bev = groundTruthBev(seq);
    if (verbose) {
      const auto& c = r.best.cost;
      std::printf("%s %-12s v0 %5.2f k %+.3f %-7s plan (%6.2f %+6.2f) expert (%6.2f %+6.2f)  safety %.2f headway %.2f "
                  "road %.2f volume %.2f comfort %.2f progress %.2f\n",
                  seq.name.c_str(), seq.layout.c_str(), req.ego.speed, req.ego.curvature,
                  std::string(commandName(seq.command)).c_str(), planned.back().x(), planned.back().y(),
                  seq.ego_trajectory.back().x(), seq.ego_trajectory.back().y(), c.safety, c.headway, c.road, c.volume,
                  c.comfort, c.progress);
    }
    if (!ours.add(planned, seq.ego_trajectory, bev, &why) || !baseline.add(straight, seq.ego_trajectory, bev, &why) ||
        !expert.add(seq.ego_trajectory, seq.ego_trajectory, bev, &why)) {
      std::fprintf(stderr, "%s: %s\n", seq.name.c_str(), why.c_str());
      ++failed;
      continue;
    }
    const auto coll = metrics::collisionsPerStep(planned, seq.ego_trajectory, bev);
    for (uint8_t c : coll.collided)
      if (c) {
        ++ours_collided_seqs;
        break;
      }
  }

  const metrics::PlanningScores s = ours.scores(), b = baseline.scores();
  std::printf("occ4d-plan-eval: %d simulated sequences (seed %llu%s%s), 6 steps x 0.5 s, oracle BEV layers\n",
              s.samples, (unsigned long long)seed, layout.empty() ? "" : ", layout ", layout.c_str());
  std::printf("  weights: safety %g headway %g road %g volume %g comfort %g progress %g%s\n", used.safety, used.headway,
              used.road, used.volume, used.comfort, used.progress, request_weights ? "" : " (reference)");
  std::printf("  planner: %.2f ms wall per plan on average (cost maps + 1800 sampled, argmin over the command's 600)\n",
              plan_ms / std::max(1, n - failed));
  std::printf("\n  %-34s %-23s | %-5s   %-19s | %s\n", "method", "L2 (m) 1s    2s    3s", "Avg.",
              "Collision (%) 1s 2s 3s", "Avg.");
  std::printf("  NoAvg (ST-P3 protocol)\n");
  printRow("occ4d planner, oracle BEV", s.l2_noavg, s.collision_noavg);
  printRow("constant velocity, straight", b.l2_noavg, b.collision_noavg);
  printPaper("paper: Drive-OccWorld^P (nuScenes)", 0.32, 0.75, 1.49, 0.85, 0.05, 0.17, 0.64, 0.29);
  printPaper("paper: UniAD", 0.48, 0.96, 1.65, 1.03, 0.05, 0.17, 0.71, 0.31);
  printPaper("paper: ST-P3", 1.72, 3.26, 4.86, 3.28, 0.44, 1.08, 3.01, 1.51);
  std::printf("  TemAvg (UniAD protocol)\n");
  printRow("occ4d planner, oracle BEV", s.l2_temavg, s.collision_temavg);
  printRow("constant velocity, straight", b.l2_temavg, b.collision_temavg);
  printPaper("paper: Drive-OccWorld^P (nuScenes)", 0.25, 0.44, 0.72, 0.47, 0.03, 0.08, 0.22, 0.11);
  printPaper("paper: UniAD", 0.44, 0.67, 0.96, 0.69, 0.04, 0.08, 0.23, 0.12);
  printPaper("paper: ST-P3", 1.33, 2.11, 2.90, 2.11, 0.23, 0.62, 1.27, 0.71);
  std::printf("\n  steps not counted because the ground-truth trajectory itself collides: %d\n", s.excluded_steps);
  std::printf("  sequences where the planner collides at some step: %d of %d; cumulative (BEV-Planner) at 3 s: %.2f %%\n",
              ours_collided_seqs, s.samples, 100 * s.collision_cumulative.at3);
  const bool pass = failed == 0 && s.collision_noavg.at3 <= max_collision_3s;
  std::printf("  collision at 3 s (NoAvg) %.3f %% vs bound %.3f %%: %s\n", 100 * s.collision_noavg.at3,
              100 * max_collision_3s, pass ? "PASS" : "FAIL");
  if (failed) std::printf("  %d sequences failed (see stderr)\n", failed);
  return pass ? 0 : 1;
}
